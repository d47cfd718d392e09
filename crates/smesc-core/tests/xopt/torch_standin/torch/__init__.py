"""A stand-in for the few names of `torch` that Xopt's serialization helpers touch when
`xopt` is imported (xopt/pydantic.py and xopt/utils.py import torch at module level).

The comparison in `../bounded_es_xopt.py` runs Xopt's ExtremumSeekingGenerator, which is pure
NumPy and never calls torch; this module only lets `import xopt` succeed in a small test-only
environment without the multi-gigabyte torch wheels. It is put on `sys.path` only when the real
torch cannot be imported.
"""


class _Module:
    pass


class _Namespace:
    Module = _Module


nn = _Namespace()


class Tensor:
    pass


class dtype:
    pass


class device:
    def __init__(self, *args, **kwargs):
        self.args = args


float32 = "torch.float32"
float64 = "torch.float64"


def save(*args, **kwargs):
    raise RuntimeError("torch stand-in: serialization of torch objects is not available")


def load(*args, **kwargs):
    raise RuntimeError("torch stand-in: serialization of torch objects is not available")
