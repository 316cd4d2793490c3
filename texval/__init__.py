"""texval: texture-mapping techniques measured against a Mitsuba reference."""

__version__ = "0.1.0"
