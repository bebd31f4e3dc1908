"""Markdown tables of the robot spec, for models/README.md.

``python -m handwalk.model.tables`` prints them; a test checks that the
README carries the current ones.
"""

from __future__ import annotations

from handwalk.model import spec


def _shape(s: spec.Shape) -> str:
    if isinstance(s, spec.Box):
        return "box " + " × ".join(f"{x:g}" for x in s.size)
    if isinstance(s, spec.Cylinder):
        return f"cylinder r {s.radius:g}, l {s.length:g}"
    return f"sphere r {s.radius:g}"


def links_table() -> str:
    rows = ["| link | mass [kg] | shape [m] | CoM in link frame [m] |", "|---|---|---|---|"]
    for link in spec.LINKS:
        com = ", ".join(f"{x:g}" for x in link.p_LS)
        rows.append(f"| {link.name} | {link.mass:g} | {_shape(link.shape)} | ({com}) |")
    rows.append(f"| **total** | **{spec.total_mass():g}** | | |")
    return "\n".join(rows)


def joints_table() -> str:
    rows = [
        "| joint | axis | range | velocity | effort | Kp | Kd | rotor inertia [kg·m²] | gear ratio | reflected inertia |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name in spec.ACTUATED_JOINTS:
        j = spec.JOINT_BY_NAME[name]
        a = j.actuator
        unit = "m" if j.kind == "prismatic" else "rad"
        rows.append(
            f"| {name} | ({', '.join(f'{x:g}' for x in j.axis)}) | [{j.lower:g}, {j.upper:g}] {unit} "
            f"| {j.velocity:g} | {a.effort:g} | {a.kp:g} | {a.kd:g} | {a.rotor_inertia:g} "
            f"| {a.gear_ratio:g} | {a.rotor_inertia * a.gear_ratio ** 2:.3g} |"
        )
    return "\n".join(rows)


if __name__ == "__main__":
    print(links_table())
    print()
    print(joints_table())
