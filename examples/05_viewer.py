"""05: the web viewer on a mesh, headless: start it, print its address, stop.

``grasp view MESH`` does the same and waits for Ctrl-C. Here the viewer listens on a
free port of 127.0.0.1 for a few seconds (the first argument, default 2): open the
printed address in a browser meanwhile to see the object, press Plan to run the
planner in the background and Squeeze to play the validation back.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from planner.viewer import open_viewer
from planner.viewer.app import ViewerOptions

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 2.0
    app = open_viewer(ROOT / "objects" / "toy_plane.stl", ViewerOptions(port=0, lite=True))
    try:
        print(f"viewer at {app.url} (for {seconds:g} s)", flush=True)
        time.sleep(seconds)
    finally:
        app.stop()
    print("viewer stopped")


if __name__ == "__main__":
    main()
