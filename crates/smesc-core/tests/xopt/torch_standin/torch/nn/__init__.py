from torch import _Module as Module  # noqa: F401
