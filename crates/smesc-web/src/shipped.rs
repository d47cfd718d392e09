//! The scenarios the page lists: the `*.toml` files of a folder, or, without one, the
//! repository's `scenarios/*.toml` as built into the binary (by `build.rs`), so that the page
//! offers them wherever the server is started.

use std::path::PathBuf;

mod built_in {
    include!(concat!(env!("OUT_DIR"), "/shipped.rs"));
}

/// The scenario files built into the binary, `(file name, text)`, sorted by name.
#[must_use]
pub fn shipped_scenarios() -> &'static [(&'static str, &'static str)] {
    built_in::SHIPPED
}

/// Where the listed scenarios come from.
#[derive(Clone, Debug)]
pub(crate) enum Source {
    /// The copies built into the binary.
    BuiltIn,
    /// A folder's `*.toml` files, read when asked for.
    Dir(PathBuf),
}

impl Source {
    pub(crate) fn of(dir: Option<PathBuf>) -> Self {
        dir.map_or(Self::BuiltIn, Self::Dir)
    }

    /// The file names offered, sorted.
    pub(crate) fn files(&self) -> Vec<String> {
        match self {
            Self::BuiltIn => built_in::SHIPPED
                .iter()
                .map(|(name, _)| (*name).to_string())
                .collect(),
            Self::Dir(dir) => {
                let mut files: Vec<String> = std::fs::read_dir(dir)
                    .into_iter()
                    .flatten()
                    .flatten()
                    .filter(|e| e.path().is_file())
                    .filter_map(|e| e.file_name().into_string().ok())
                    .filter(|name| name.ends_with(".toml") && !name.starts_with('.'))
                    .collect();
                files.sort();
                files
            }
        }
    }

    /// The text of `file`, one of [`Source::files`] (no paths, nothing outside the folder);
    /// `None` for a name that is not offered.
    pub(crate) fn read(&self, file: &str) -> Option<std::io::Result<String>> {
        match self {
            Self::BuiltIn => built_in::SHIPPED
                .iter()
                .find(|(name, _)| *name == file)
                .map(|(_, text)| Ok((*text).to_string())),
            Self::Dir(dir) => self
                .files()
                .iter()
                .any(|f| f == file)
                .then(|| std::fs::read_to_string(dir.join(file))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_built_in_scenarios_are_the_repository_folder() {
        let dir = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios"));
        let on_disk = Source::Dir(dir.clone()).files();
        assert!(on_disk.len() >= 30, "{on_disk:?}");
        assert_eq!(Source::BuiltIn.files(), on_disk);
        let text = Source::BuiltIn
            .read("thesis-fig-2.8.toml")
            .expect("offered")
            .expect("read");
        assert_eq!(
            text,
            std::fs::read_to_string(dir.join("thesis-fig-2.8.toml")).unwrap()
        );
        assert!(Source::BuiltIn.read("../Cargo.toml").is_none());
        assert!(Source::Dir(dir).read("../Cargo.toml").is_none());
    }
}
