"""Tuner plugins (cuckoo search, random search, ...). Filled by the tuners issue."""

__all__: list[str] = []
