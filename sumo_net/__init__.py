"""The SUMO road network of lcsim, shipped as package data (see README.md in this folder)."""

from pathlib import Path

NET_DIR = Path(__file__).parent
NET_FILE = NET_DIR / "highway.net.xml"

__all__ = ["NET_DIR", "NET_FILE"]
