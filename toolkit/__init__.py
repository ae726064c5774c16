"""toolkit: rigged virtual humans to UsdSkel and glTF 2.0 skins."""
__version__ = "0.1.0"
