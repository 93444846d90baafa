"""
building_vibration: a tall building and its foundation under wind and earthquake.

The numerical core (configuration, parameters, structure, modal analysis, spectra,
integration, records) imports numpy, scipy and PyYAML only; the ROS 2 nodes are thin
adapters over it.
"""

__version__ = "0.1.0"
