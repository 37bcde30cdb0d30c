"""Body-configuration-aware wheel control for omni-directional vehicles (Chugo et al., 2009)."""

__version__ = '0.1.0'
