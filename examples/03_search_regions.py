"""03: the orientation search on a 3-D mesh, and the independent contact regions.

Searches every orientation of the toy plane for the best match of the frictionless
7-contact prototype ``barrel7`` (paper Sec. 10-11), the new contacts with friction,
then computes each contact's exact region {cq_i >= t} at the best orientation, with
t half the guaranteed bound. Any choice of one point in each region has quality at
least t.
"""

from __future__ import annotations

from pathlib import Path

from planner import load_mesh, load_prototype, synthesize_contacts
from planner.regions import contact_regions

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    mesh = load_mesh(ROOT / "objects" / "toy_plane.stl")
    proto = load_prototype("barrel7")
    friction = (0.5, 6)  # the new contacts have Coulomb friction (mu 0.5, 6-edge cones)
    result = synthesize_contacts(mesh, proto, friction=friction, covering_deg=20.0, top_k=1)
    best = result.best
    upper = result.certificate.upper_bound
    print(
        f"best orientation: bound {best.lower_bound:.4f}, exact Q {best.quality:.4f} "
        f"(Q_proto {result.prototype_quality:.4f}); certificate <= {upper:.4f}"
    )
    if best.lower_bound <= 0:
        print("no orientation with a positive bound: no regions")
        return
    regions = contact_regions(
        mesh,
        proto.generalize(),
        best.orientation.rotation,
        torque_scale=proto.torque_scale,
        threshold=0.5 * best.lower_bound,
        friction=friction,
    )
    for i, area in enumerate(regions.areas):
        print(f"contact {i}: region area on faces {1e4 * area:.2f} cm^2")


if __name__ == "__main__":
    main()
