"""MAVLink missions from MDS plans: the translation (shared by calculation and drone interface) and
exports."""

from shared.mavlink.exports import export_files
from shared.mavlink.translation import PROFILES, translate

__all__ = ["PROFILES", "export_files", "translate"]
