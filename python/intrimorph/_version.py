"""The package's version, in a module of its own so that any module may read it without
importing the package's facade (``intrimorph/__init__.py`` imports nearly everything)."""

__version__ = "0.1.0"
