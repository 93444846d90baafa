# Copyright 2026 building_vibration developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
The package's error family.

Every error the package raises on purpose derives from :class:`BuildingVibrationError`,
and its message is one line a user can act on (what is wrong, what is allowed).  The
domain errors live with their modules and keep a standard base too, so existing
``except ValueError`` code still works:

=========================================  ======================================
error                                      raised for
=========================================  ======================================
``config.ConfigError`` (ValueError)        configuration files, keys and values
``units.UnitError`` (ValueError)           quantities with units
``records.RecordError`` (ValueError)       CSV excitation records
``accelerogram.RecordFormatError``         accelerogram files (.AT2, .csv)
``bag.BagError``, ``bag.BagWriteError``    MCAP logs that cannot be read / written
``cdr.CdrError`` (ValueError)              CDR payloads
``msgdefs.MessageDefinitionError``         message types without a definition
``synchronise.Rejected`` (ValueError)      an excitation sample the simulator refuses
``cli.CliError``                           command-line arguments
``nodes.common.NodeStartError``            node parameters at start
=========================================  ======================================

The command line and the nodes catch :class:`BuildingVibrationError` and print its
message on one line (exit status 2).
"""

__all__ = ["BuildingVibrationError"]


class BuildingVibrationError(Exception):
    """Base of every error building_vibration raises; the message is one line."""
