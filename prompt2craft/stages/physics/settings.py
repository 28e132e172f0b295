"""``PhysicsSettings``: every setting of the MuJoCo model of a craft, with units and defaults."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from prompt2craft.errors import ConfigurationError

if TYPE_CHECKING:
    from prompt2craft.model.rules import Rule

Integrator = Literal["euler", "implicitfast", "implicit", "rk4"]
Cone = Literal["pyramidal", "elliptic"]
Solver = Literal["newton", "cg", "pgs"]


@dataclass(frozen=True)
class PhysicsSettings:
    """Settings of the simulated craft (paper defaults: ×10, 10 kg per part, friction 0.5, 500 Hz).

    The simulation runs in metres: a craft length ``mm`` becomes ``mm * scale / 1000`` m. Every
    length below that ends in ``_m`` is in simulation metres (after scaling).

    Attributes:
        scale: Factor applied to every craft length (paper: 10, "for stability").
        part_mass_kg: Mass of every part, whatever its size (kg; paper: 10 kg).
        friction: Sliding friction coefficient of every geom and of the floor (paper: 0.5).
        bearing_friction: Sliding friction between a holed part and a part inserted NON_FIXED
            into its hole (an axle in its hole, a wheel on its axle); 0 (the default) makes that
            contact frictionless, a plain bearing. With the paper's 0.5 there, an axle turning
            in a hole's polygon makes its body hop (docs/physics.md, "Bearings").
        torsional_friction: Torsional friction (m), used only with ``condim`` 4 or 6 (MuJoCo's
            default 0.005).
        rolling_friction: Rolling friction (m), used only with ``condim`` 6 (MuJoCo's default
            0.0001).
        timestep_s: Simulation time step (s; paper: 500 Hz).
        gravity_m_s2: Gravity along -Z (m/s²).
        condim: Contact dimensionality (1 frictionless, 3 sliding friction, 4 + torsional,
            6 + rolling). 3: only sliding friction acts, as in the paper.
        hole_segments: Segments around a hole when a holed part is split into convex pieces.
        integrator: MuJoCo integrator. ``implicitfast`` treats joint damping and velocity
            terms implicitly: stabler than ``euler`` at the same cost, and recommended by MuJoCo.
        solver: Constraint solver (``newton`` converges in few iterations on contact stacks).
        cone: Friction cone. ``pyramidal`` is MuJoCo's default and the cheapest; ``elliptic``
            is closer to Coulomb friction (less creep on slopes).
        impratio: Ratio of friction to normal constraint impedance (MuJoCo's default 1). Higher
            values make friction stiffer: less creep below the friction limit.
        iterations: Maximum solver iterations per step (MuJoCo's default 100).
        ls_iterations: Maximum line-search iterations per solver iteration (MuJoCo: 50).
        tolerance: Solver tolerance (MuJoCo's default 1e-8).
        margin_m: Contact margin (m): contacts are generated, and act, when geoms are closer
            than this. 0 keeps touching faces exactly touching (a positive margin lifts resting
            parts by about the margin).
        solref_timeconst_s: Contact stiffness as a time constant (s), MuJoCo's default 0.02;
            it must be at least twice ``timestep_s``.
        solref_dampratio: Contact damping ratio (1 = critical; MuJoCo's default).
        noslip_iterations: Extra no-slip solver iterations (0 = off, MuJoCo's default).
    """

    scale: float = 10.0
    part_mass_kg: float = 10.0
    friction: float = 0.5
    bearing_friction: float = 0.0
    torsional_friction: float = 0.005
    rolling_friction: float = 0.0001
    timestep_s: float = 0.002
    gravity_m_s2: float = 9.81
    condim: int = 3
    hole_segments: int = 24
    integrator: Integrator = "implicitfast"
    solver: Solver = "newton"
    cone: Cone = "pyramidal"
    impratio: float = 1.0
    iterations: int = 100
    ls_iterations: int = 50
    tolerance: float = 1e-8
    margin_m: float = 0.0
    solref_timeconst_s: float = 0.02
    solref_dampratio: float = 1.0
    noslip_iterations: int = 0

    def __post_init__(self) -> None:
        positive = (
            "scale",
            "part_mass_kg",
            "timestep_s",
            "tolerance",
            "solref_timeconst_s",
            "impratio",
        )
        non_negative = (
            "friction",
            "bearing_friction",
            "torsional_friction",
            "rolling_friction",
            "gravity_m_s2",
            "margin_m",
            "solref_dampratio",
        )
        for name in positive + non_negative:
            value = getattr(self, name)
            ok = isinstance(value, int | float) and not isinstance(value, bool)
            ok = ok and math.isfinite(value) and (value > 0 if name in positive else value >= 0)
            if not ok:
                bound = "> 0" if name in positive else ">= 0"
                raise ConfigurationError(
                    f"PhysicsSettings.{name} must be a finite number {bound}, got {value!r}"
                )
        for name, low in (
            ("hole_segments", 3),
            ("iterations", 1),
            ("ls_iterations", 1),
            ("noslip_iterations", 0),
        ):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= low):
                raise ConfigurationError(
                    f"PhysicsSettings.{name} must be an integer >= {low}, got {value!r}"
                )
        choices: dict[str, tuple[object, ...]] = {
            "condim": (1, 3, 4, 6),
            "integrator": ("euler", "implicitfast", "implicit", "rk4"),
            "solver": ("newton", "cg", "pgs"),
            "cone": ("pyramidal", "elliptic"),
        }
        for name, allowed in choices.items():
            value = getattr(self, name)
            if value not in allowed or isinstance(value, bool):
                raise ConfigurationError(
                    f"PhysicsSettings.{name} must be one of {', '.join(map(repr, allowed))}, "
                    f"got {value!r}"
                )
        if self.solref_timeconst_s < 2 * self.timestep_s:
            raise ConfigurationError(
                f"PhysicsSettings.solref_timeconst_s ({self.solref_timeconst_s:g} s) must be at "
                f"least twice timestep_s ({self.timestep_s:g} s), or contacts become unstable"
            )

    def rules(self) -> tuple[Rule, ...]:
        """How the craft is simulated, as the prompt states it."""
        from prompt2craft.model.rules import Rule

        bearing = (
            "without friction (a plain bearing)"
            if self.bearing_friction == 0
            else f"with friction {self.bearing_friction:g}"
        )
        return (
            Rule(
                (),
                f"Physics: the craft is simulated scaled x{self.scale:g} (a 100 mm part is "
                f"{100 * self.scale / 1000:g} m long there; figures below are at craft scale, "
                f"in mm, unless they say 'in simulation'); every part weighs "
                f"{self.part_mass_kg:g} kg whatever its size, under gravity "
                f"{self.gravity_m_s2:g} m/s2, with friction {self.friction:g} on the ground and "
                "between parts. FIXED parts move as one rigid body; NON_FIXED parts are free "
                "and held only by their shapes, and a part inserted NON_FIXED in a hole turns "
                f"and slides along the hole's axis {bearing}.",
            ),
        )

    @property
    def friction_vector(self) -> tuple[float, float, float]:
        """MuJoCo's geom friction: (sliding, torsional, rolling)."""
        return (self.friction, self.torsional_friction, self.rolling_friction)

    @property
    def metres_per_mm(self) -> float:
        """Simulation metres per craft millimetre (``scale / 1000``)."""
        return self.scale / 1000.0

    def to_m(self, mm: float) -> float:
        """A craft length (mm) in simulation metres."""
        return mm * self.metres_per_mm

    def to_mm(self, metres: float) -> float:
        """A simulation length (m) in craft millimetres."""
        return metres / self.metres_per_mm
