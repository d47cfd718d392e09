//! The plants a server may run, as `smesc serve` is given them (`--plant NAME=ADDRESS`, a
//! `--plants` file): each a name and a link address, checked when read.

use std::path::Path;

use smesc_link::Endpoint;

/// A plant the server may run: its name in the page, and where it is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PlantEntry {
    /// The name the page shows and asks for (letters, digits, `-`, `_`, `.`; at most 64).
    pub name: String,
    /// `tcp:HOST:PORT` or `cmd:COMMAND`.
    pub address: String,
}

impl PlantEntry {
    /// A plant `NAME=tcp:HOST:PORT` or `NAME=cmd:COMMAND`, as `smesc serve --plant` takes it.
    ///
    /// # Errors
    /// The reason in words, without the flag's name.
    pub fn parse(text: &str) -> Result<Self, String> {
        let (name, address) = text
            .split_once('=')
            .ok_or_else(|| format!("`{text}` is not NAME=tcp:HOST:PORT or NAME=cmd:COMMAND"))?;
        Self::new(name.trim(), address.trim())
    }

    /// A plant of this name at this address (`tcp:HOST:PORT` or `cmd:COMMAND`).
    ///
    /// # Errors
    /// The reason in words: a name of other characters or over 64, an address of another
    /// kind, a command that does not split into words, a TCP address without a port.
    pub fn new(name: &str, address: &str) -> Result<Self, String> {
        let name_ok = !name.is_empty()
            && name.len() <= 64
            && name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c));
        if !name_ok {
            return Err(format!(
                "plant name {name:?}: must be 1 to 64 letters, digits, `-`, `_` or `.`"
            ));
        }
        let entry = Self {
            name: name.into(),
            address: address.into(),
        };
        entry.endpoint()?;
        Ok(entry)
    }

    /// The link's endpoint.
    ///
    /// # Errors
    /// As [`PlantEntry::new`].
    pub fn endpoint(&self) -> Result<Endpoint, String> {
        let name = &self.name;
        if let Some(addr) = self.address.strip_prefix("tcp:") {
            let port = addr.rsplit_once(':').map(|(_, p)| p.parse::<u16>());
            if addr.trim().is_empty() || !matches!(port, Some(Ok(_))) {
                return Err(format!(
                    "plant {name}: `tcp:{addr}` is not tcp:HOST:PORT (a port of 0 to 65535)"
                ));
            }
            Ok(Endpoint::tcp(addr.trim()))
        } else if let Some(cmd) = self.address.strip_prefix("cmd:") {
            if cmd.trim().is_empty() {
                return Err(format!("plant {name}: `cmd:` names no command"));
            }
            Endpoint::command_line(cmd).map_err(|e| format!("plant {name}: cmd:{cmd}: {e}"))
        } else {
            Err(format!(
                "plant {name}: `{}` is neither tcp:HOST:PORT nor cmd:COMMAND",
                self.address
            ))
        }
    }
}

/// The plants of a TOML file's `[plants]` table (`NAME = "tcp:HOST:PORT"` or
/// `NAME = "cmd:COMMAND"`), as `smesc serve --plants FILE` reads it.
///
/// # Errors
/// The reason, naming the file and the key: it cannot be read, is not TOML, has another
/// table or key than `[plants]`, or a plant that [`PlantEntry::new`] refuses.
pub fn read_plants_file(path: &Path) -> Result<Vec<PlantEntry>, String> {
    let file = path.display();
    let meta = std::fs::metadata(path).map_err(|e| format!("{file}: cannot read: {e}"))?;
    if !meta.is_file() || meta.len() > 1 << 20 {
        return Err(format!("{file}: not a regular file of at most 1 MiB"));
    }
    let text = std::fs::read_to_string(path).map_err(|e| format!("{file}: cannot read: {e}"))?;
    let table: toml::Table = text.parse().map_err(|e| format!("{file}: not TOML: {e}"))?;
    if let Some(other) = table.keys().find(|k| *k != "plants") {
        return Err(format!(
            "{file}: key `{other}`: unknown key; the file has one table, [plants]"
        ));
    }
    let Some(plants) = table.get("plants").and_then(toml::Value::as_table) else {
        return Err(format!(
            "{file}: no [plants] table of NAME = \"tcp:...\" | \"cmd:...\""
        ));
    };
    plants
        .iter()
        .map(|(name, v)| {
            let address = v.as_str().ok_or_else(|| {
                format!("{file}: key `plants.{name}`: must be a string \"tcp:HOST:PORT\" or \"cmd:COMMAND\"")
            })?;
            PlantEntry::new(name, address).map_err(|e| format!("{file}: key `plants.{name}`: {e}"))
        })
        .collect()
}
