"""Frozen parameter sets of the plant: the arm, its muscles and an estimate.

Every quantity is in SI units (m, kg, kg m^2, N m s/rad, m/s^2). Each class
validates itself when built, so a bad value is reported with its field name at
the place it was given, never deep inside a simulation. ``dataclasses.replace``
makes variants for sweeps.

The defaults are the paper's Table 1 (true plant), Table 2 (muscle
arrangement) and Table 3 (the controller's estimates).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import GeometryError, ParameterError
from .checks import choices, four, pair, scalar, show

__all__ = [
    "ARM_LAYOUT",
    "BODIES",
    "COM_REACH",
    "ESTIMATE_FACTOR",
    "SITE_LAYOUT",
    "SITE_REACH",
    "ArmParameters",
    "check_com",
    "Estimate",
    "Muscle",
    "MuscleGeometry",
]

#: Body names a muscle site may be fixed to, in the order of their index.
BODIES = ("world", "link1", "link2")

#: The layout of :meth:`ArmParameters.packed`, the arm as the compiled code reads it:
#: lengths L1, L2 (m), masses (kg), centres of mass (m), inertias (kg m^2),
#: viscosities (N m s/rad) and gravity (m/s^2), by index.
ARM_LAYOUT = ("L1", "L2", "M1", "M2", "LG1", "LG2", "I1", "I2", "B1", "B2", "G")
L1, L2, M1, M2, LG1, LG2, I1, I2, B1, B2, G = range(len(ARM_LAYOUT))
#: The layout of :meth:`MuscleGeometry.packed`, one row per muscle: each site's
#: body (its index in :data:`BODIES`) and its coordinates in that body's frame (m).
SITE_LAYOUT = ("origin_body", "origin_x", "origin_y", "insertion_body", "insertion_x", "insertion_y")
ORIGIN_BODY, ORIGIN_X, ORIGIN_Y, INSERTION_BODY, INSERTION_X, INSERTION_Y = range(len(SITE_LAYOUT))

# What an arm can be. Values beyond these bounds describe no arm: they are
# refused naming the field, before any of them reaches the physics (a site
# 1e300 m away overflows the moment arms; one 1e10 m away runs, meaninglessly).
#: A muscle site lies within ``SITE_REACH`` arm spans, SITE_REACH (L1 + L2), of
#: the joint its body turns about (the shoulder for the world and link 1, the
#: elbow for link 2). The paper's sites lie within 0.37 m, a third of that
#: bound (1.098 m).
SITE_REACH = 2.0
#: A link's centre of mass lies within ``COM_REACH`` times the link's length of
#: its proximal joint, on either side: |lg_i| <= COM_REACH L_i; the controller's
#: believed centres of mass too, against the true link lengths.
COM_REACH = 1.0
#: The controller's believed link lengths and masses are at most
#: ``ESTIMATE_FACTOR`` times the true ones (the atlas draws them within twice).
ESTIMATE_FACTOR = 10.0


def check_com(name: str, com: tuple[float, float], length: tuple[float, float], length_name: str) -> None:
    """Raise naming ``name`` unless each centre of mass (m) lies within COM_REACH link lengths of its joint.

    ``length_name`` names where the link lengths (m) come from, for the message.
    """
    for i in range(2):
        if abs(com[i]) > COM_REACH * length[i]:
            raise ParameterError(
                f"{com[i]:.6g} m puts the centre of mass of link {i + 1} beyond the link's length "
                f"({length[i]:.6g} m, {length_name}[{i}]); it must lie within "
                + ("" if COM_REACH == 1 else f"{COM_REACH:g} times ")
                + "that length of the joint",
                field=name,
            )


@dataclass(frozen=True)
class ArmParameters:
    """The two-link arm in the vertical plane (paper Table 1).

    Attributes
    ----------
    length : (float, float)
        Link lengths L1, L2 in m.
    mass : (float, float)
        Link masses m1, m2 in kg (muscle mass included).
    com : (float, float)
        Distance of each link's centre of mass from its proximal joint,
        along the link, lg1, lg2 in m. A scenario's arm needs |lg_i| <= L_i
        (:data:`COM_REACH`); the record alone does not check it, so that the
        arm a controller believes (the true one with believed lengths) is one.
    inertia : (float, float)
        Moment of inertia of each link about its centre of mass, I1, I2 in
        kg m^2.
    viscosity : (float, float)
        Joint viscosity b1, b2 in N m s/rad.
    gravity : float
        Gravitational acceleration in m/s^2, acting along -y.
    """

    length: tuple[float, float] = (0.315, 0.234)
    mass: tuple[float, float] = (1.439, 1.089)
    com: tuple[float, float] = (0.147, 0.119)
    inertia: tuple[float, float] = (0.011, 0.004)
    viscosity: tuple[float, float] = (1.0, 1.0)
    gravity: float = 9.81

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "length", pair("arm.length", self.length, positive=True))
        set_(self, "mass", pair("arm.mass", self.mass, positive=True))
        set_(self, "com", pair("arm.com", self.com))
        set_(self, "inertia", pair("arm.inertia", self.inertia, positive=True))
        set_(self, "viscosity", pair("arm.viscosity", self.viscosity, nonnegative=True))
        set_(self, "gravity", scalar("arm.gravity", self.gravity))

    def packed(self) -> np.ndarray:
        """The parameters as the flat float64 array the compiled kernels read.

        Layout :data:`ARM_LAYOUT`: ``[L1, L2, m1, m2, lg1, lg2, I1, I2, b1, b2, g]``.
        A new array each call (built once per arm, then copied).
        """
        built = self.__dict__.get("_packed")
        if built is None:
            built = np.array(
                [*self.length, *self.mass, *self.com, *self.inertia, *self.viscosity, self.gravity],
                dtype=np.float64,
            )
            object.__setattr__(self, "_packed", built)
        return built.copy()

    @property
    def reach(self) -> tuple[float, float]:
        """Inner and outer radius of the reachable annulus, in m."""
        l1, l2 = self.length
        return abs(l1 - l2), l1 + l2

    def check_reach(self, x, *, name: str = "x") -> tuple[float, float]:
        """``x`` (m) as two floats, if it lies inside the open reachable annulus.

        Raises
        ------
        GeometryError
            If ``x`` lies outside |L1 - L2| < |x| < L1 + L2: on its border the
            arm is singular, beyond it out of reach. ``name`` is the field
            reported.
        """
        xv = pair(name, x)
        r = math.hypot(*xv)
        inner, outer = self.reach
        # a margin of 1e-9 m keeps postures with cond(J) ~ 1e9 out
        if not (inner + 1e-9 < r < outer - 1e-9):
            raise GeometryError(
                f"{list(xv)} is at distance {r:.6g} m from the shoulder; "
                f"the arm reaches only {inner:.6g} m < |x| < {outer:.6g} m",
                field=name,
            )
        return xv


@dataclass(frozen=True)
class Muscle:
    """One muscle: a straight line from an origin site to an insertion site.

    Each site is fixed to a body (``"world"``, ``"link1"`` or ``"link2"``) and
    given in that body's own frame (x along the link, origin at the body's
    proximal joint), in m.

    Attributes
    ----------
    name : str
        The muscle's name (unique within a :class:`MuscleGeometry`).
    origin_body : {"world", "link1", "link2"}
        The body the origin site is fixed to.
    origin : tuple of float
        The origin site (x, y) in ``origin_body``'s frame, m.
    insertion_body : {"world", "link1", "link2"}
        The body the insertion site is fixed to; not ``origin_body``.
    insertion : tuple of float
        The insertion site (x, y) in ``insertion_body``'s frame, m.

    Raises
    ------
    ParameterError
        For a body that is not one of ``"world"``, ``"link1"``, ``"link2"``;
        for an origin and insertion on the same body (such a muscle spans no
        joint); for a site that is not two finite numbers, naming
        ``muscle 'NAME': origin`` or ``insertion``.
    """

    name: str
    origin_body: str
    origin: tuple[float, float]
    insertion_body: str
    insertion: tuple[float, float]

    def __post_init__(self):
        for key in ("origin_body", "insertion_body"):
            body = getattr(self, key)
            if body not in BODIES:
                raise ParameterError(
                    f"muscle {show(self.name)}: {key} must be {choices(BODIES)}, got {show(body)}"
                )
        if self.origin_body == self.insertion_body:
            raise ParameterError(
                f"muscle {self.name!r}: origin and insertion are on the same body "
                f"({self.origin_body}); such a muscle spans no joint"
            )
        object.__setattr__(self, "origin", pair(f"muscle {self.name!r}: origin", self.origin))
        object.__setattr__(self, "insertion", pair(f"muscle {self.name!r}: insertion", self.insertion))


#: For each of the paper's six muscles (in :func:`_paper_muscles`' order), the
#: offsets (key, index) that place its origin's and its insertion's x and y.
_PAPER_SITE_OFFSETS = (
    ((("h", 0), ("d", 0)), (("a", 0), ("s", 0))),
    ((("h", 1), ("d", 1)), (("a", 1), ("s", 1))),
    ((("h", 2), ("d", 2)), (("a", 2), ("s", 2))),
    ((("h", 3), ("d", 3)), (("a", 3), ("s", 3))),
    ((("u", 0), ("b", 0)), (("u", 2), ("b", 2))),
    ((("u", 1), ("b", 1)), (("u", 3), ("b", 3))),
)


def _paper_muscles(l1, a, b, d, h, u, s) -> tuple[Muscle, ...]:
    """The paper's six muscles (eq. 4, row 5 corrected) from link 1's length and the Table 2 offsets (m)."""
    return (
        Muscle("shoulder_flexor", "world", (-h[0], d[0]), "link1", (a[0], s[0])),
        Muscle("shoulder_extensor", "world", (h[1], d[1]), "link1", (a[1], -s[1])),
        Muscle("elbow_flexor", "link1", (l1 - h[2], d[2]), "link2", (a[2], s[2])),
        Muscle("elbow_extensor", "link1", (l1 + h[3], d[3]), "link2", (a[3], -s[3])),
        Muscle("biarticular_flexor", "world", (-u[0], b[0]), "link2", (u[2], b[2])),
        Muscle("biarticular_extensor", "world", (u[1], b[1]), "link2", (-u[3], b[3])),
    )


@dataclass(frozen=True)
class MuscleGeometry:
    """The set of muscles, as data: any planar site-to-site arrangement.

    The default is the paper's six muscles (SPEC sec. 3, Table 2 offsets),
    built by :meth:`paper`.

    Attributes
    ----------
    muscles : tuple of Muscle
        The sites.
    paper_offsets : tuple, optional
        Set by :meth:`paper`: ``(length1, a, b, d, h, u, s)``, what the
        geometry was built from, so that a :class:`~musculo.Scenario` can
        rebuild it for its own link length (:meth:`for_length1`). Not
        compared: two geometries with the same sites are equal.
    """

    muscles: tuple[Muscle, ...] = field(default_factory=lambda: MuscleGeometry.paper().muscles)
    paper_offsets: tuple | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        muscles = tuple(self.muscles)
        if len(muscles) < 3:
            raise ParameterError(
                f"muscles: at least 3 muscles are needed to actuate 2 joints with "
                f"pull-only forces, got {len(muscles)}"
            )
        names = [m.name for m in muscles]
        if len(set(names)) != len(names):
            raise ParameterError(f"names must be unique, got {show(names)}", field="muscles")
        object.__setattr__(self, "muscles", muscles)
        # offsets describe the sites only while they still build them (a
        # dataclasses.replace of the muscles makes explicit sites)
        if self.paper_offsets is not None and muscles != _paper_muscles(*self.paper_offsets):
            object.__setattr__(self, "paper_offsets", None)

    def __len__(self) -> int:
        return len(self.muscles)

    @property
    def names(self) -> tuple[str, ...]:
        """The muscles' names, in order (built once per geometry)."""
        names = self.__dict__.get("_names")
        if names is None:
            names = tuple(m.name for m in self.muscles)
            object.__setattr__(self, "_names", names)
        return names

    @classmethod
    def paper(
        cls,
        length1: float = 0.315,
        a: float | Sequence[float] = 0.120,
        b: float | Sequence[float] = 0.020,
        d: float | Sequence[float] = 0.020,
        h: float | Sequence[float] = 0.050,
        u: float | Sequence[float] = 0.050,
        s: float | Sequence[float] = 0.010,
    ) -> MuscleGeometry:
        """The paper's six muscles (eq. 4 with the row-5 erratum, Table 2).

        Parameters
        ----------
        length1 : float
            Length L1 of link 1 in m; the elbow muscles' origins are placed
            relative to the elbow.
        a, b, d, h, u, s : float or sequence of 4 floats
            The attachment offsets of Table 2, in m (the paper gives mm).

        Notes
        -----
        Erratum: the paper prints muscle 5's first term as
        ``u1 - L1 C1 + u3 C12 - b3 S12``; a point fixed to link 2 requires
        ``u1 + L1 C1 + u3 C12 - b3 S12``. With sites, the correct form follows
        by construction.
        """
        a, b, d, h, u, s = (four(k, v) for k, v in zip("abdhus", (a, b, d, h, u, s), strict=True))
        l1 = scalar("arm.length[0]", length1, positive=True)
        offsets = (l1, a, b, d, h, u, s)
        return cls(paper_offsets=offsets, muscles=_paper_muscles(*offsets))

    def for_length1(self, length1: float) -> MuscleGeometry:
        """This geometry on an arm whose link 1 is ``length1`` m long.

        A geometry built by :meth:`paper` follows the link length: of its
        sites only the elbow muscles' origins depend on L1 (they sit on link 1
        at L1 - h3 and L1 + h4, i.e. h3 and h4 from the elbow); every other
        offset is measured from the shoulder or, on link 2, from the elbow,
        and stays. Explicit sites (``MuscleGeometry(muscles)``) are kept as
        they are.
        """
        if self.paper_offsets is None or self.paper_offsets[0] == length1:
            return self
        _, *offsets = self.paper_offsets
        return MuscleGeometry.paper(length1, *offsets)

    def check_reach(self, length: tuple[float, float], *, table: str = "muscles") -> None:
        """Refuse a site beyond :data:`SITE_REACH` arm spans of the joint its body turns about.

        ``length`` holds the link lengths L1, L2 (m) of the arm the sites are
        on: for the controller's believed sites, the believed lengths.
        ``table`` is where the sites were given (``"muscles"`` or
        ``"estimate.muscles"``). Sites on the world and on link 1 are measured
        from the shoulder, sites on link 2 from the elbow (the origins of
        their frames).

        Raises
        ------
        ParameterError
            Naming the paper offset that puts the site there
            (``muscles.h``), or the explicit site (``muscles.sites[3].origin``).
        """
        limit = SITE_REACH * (length[0] + length[1])
        if self._farthest_site() <= limit:
            return
        for j, m in enumerate(self.muscles):
            for e, (end, body) in enumerate((("origin", m.origin_body), ("insertion", m.insertion_body))):
                x, y = getattr(m, end)
                r = math.hypot(x, y)
                if r <= limit:
                    continue
                joint = "elbow" if body == "link2" else "shoulder"
                problem = (
                    f"puts the {end} of muscle {m.name!r} {r:.4g} m from the {joint}; a site must lie "
                    f"within {SITE_REACH:g} (L1 + L2) = {limit:.4g} m of the joint its body turns about"
                )
                if self.paper_offsets is not None and j < len(_PAPER_SITE_OFFSETS):
                    offsets = dict(zip("abdhus", self.paper_offsets[1:], strict=True))
                    key, i = max(_PAPER_SITE_OFFSETS[j][e], key=lambda ki: abs(offsets[ki[0]][ki[1]]))
                    value = offsets[key][i]
                    raise ParameterError(f"{value:.6g} m ({key}[{i}]) {problem}", field=f"{table}.{key}")
                raise ParameterError(f"{[x, y]} m {problem}", field=f"{table}.sites[{j}].{end}")

    def _farthest_site(self) -> float:
        """The largest distance of a site from the joint its body turns about, m (found once per geometry).

        Each site's distance is the ``math.hypot`` :meth:`check_reach` compares, so a geometry
        whose farthest site is within the limit has every site within it.
        """
        farthest = self.__dict__.get("_farthest")
        if farthest is None:
            farthest = max(math.hypot(*site) for m in self.muscles for site in (m.origin, m.insertion))
            object.__setattr__(self, "_farthest", farthest)
        return farthest

    def offsets_table(self) -> dict | None:
        """The ``[muscles]`` table of the paper offsets this was built from (None for explicit sites)."""
        if self.paper_offsets is None:
            return None
        _, *offsets = self.paper_offsets
        return {k: list(v) for k, v in zip("abdhus", offsets, strict=True)}

    def packed(self) -> np.ndarray:
        """The sites as the (n, 6) float64 array the compiled kernels read.

        Columns :data:`SITE_LAYOUT`: ``[origin_body, ox, oy, insertion_body,
        ix, iy]``, bodies as their index in :data:`BODIES`. A new array each
        call (built once per geometry, then copied).
        """
        built = self.__dict__.get("_packed")
        if built is None:
            built = np.empty((len(self.muscles), 6), dtype=np.float64)
            for j, m in enumerate(self.muscles):
                built[j] = (
                    BODIES.index(m.origin_body),
                    *m.origin,
                    BODIES.index(m.insertion_body),
                    *m.insertion,
                )
            object.__setattr__(self, "_packed", built)
        return built.copy()


#: The estimates whose being left out means something of its own on a user's model (its own inertials).
WRITABLE_ESTIMATES = ("mass", "com")
#: Table 3 of the paper: the estimated masses (kg) and centres of mass (m), the defaults.
_TABLE3 = ((1.678, 0.950), (0.158, 0.117))


@dataclass(frozen=True)
class Estimate:
    """What the controller believes: masses and centres of mass (Table 3), and kinematics.

    The gravity compensation g_hat (eq. 15) is computed from these values and
    the believed link length L1. ``length`` and ``muscles`` (SPEC sec. 5,
    estimated kinematics) default to the plant's own: omitted, the controller
    knows the arm's geometry exactly.

    On a user's MuJoCo model (:class:`musculo.mujoco.user_model.UserModel`)
    ``mass`` and ``com`` left out mean the model's own, ``mass_scale``
    scales the model's own masses, and ``com`` may be a point [x, y, z] per
    link in its body's frame; what the user wrote is used as written.
    Whether a value was written is :attr:`written`.

    Attributes
    ----------
    mass : (float, float)
        Estimated link masses in kg.
    com : (float, float) or ((float, float, float), (float, float, float))
        Estimated centre-of-mass distances from the proximal joint along each
        link in m; or, for a MuJoCo model only, each link's centre of mass as
        a point in its body's frame, m.
    length : (float, float) or None
        Believed link lengths L1, L2 in m; None: the true ones.
    muscles : MuscleGeometry or None
        Believed muscle sites (as many muscles as the plant has); None: the
        true ones.
    mass_scale : (float, float) or None
        Believed masses as multiples of the true ones (dimensionless); not
        with ``mass``. None: ``mass``.
    written : frozenset of {"mass", "com"}
        Which of ``mass`` and ``com`` the user gave: those a scenario file's
        ``[estimate]`` table or an override names, and any that differs from
        Table 3 (a value given in Python equal to Table 3 counts as left out
        unless ``written`` names it). Not compared; a scenario's dict form
        leaves out what was not written.
    """

    mass: tuple[float, float] = (1.678, 0.950)
    com: tuple = (0.158, 0.117)
    length: tuple[float, float] | None = None
    muscles: MuscleGeometry | None = None
    mass_scale: tuple[float, float] | None = None
    written: frozenset = field(default=frozenset(), compare=False, repr=False, metadata={"file": False})

    def __post_init__(self):
        object.__setattr__(self, "mass", pair("estimate.mass", self.mass, nonnegative=True))
        object.__setattr__(self, "com", _com("estimate.com", self.com))
        given = self.written
        if isinstance(given, str) or not all(k in WRITABLE_ESTIMATES for k in given):
            raise ParameterError(
                f"expected a set of {', '.join(WRITABLE_ESTIMATES)}, got {given!r}", field="estimate.written"
            )
        differs = {k for k, v in zip(WRITABLE_ESTIMATES, _TABLE3, strict=True) if getattr(self, k) != v}
        object.__setattr__(self, "written", frozenset(given) | differs)
        if self.length is not None:
            object.__setattr__(self, "length", pair("estimate.length", self.length, positive=True))
        if self.muscles is not None and not isinstance(self.muscles, MuscleGeometry):
            raise ParameterError(
                f"must be a MuscleGeometry, got {type(self.muscles).__name__}", field="estimate.muscles"
            )
        if self.mass_scale is not None:
            scale = pair("estimate.mass_scale", self.mass_scale, nonnegative=True)
            object.__setattr__(self, "mass_scale", scale)
            if self.mass != (1.678, 0.950):
                raise ParameterError(
                    "give the believed masses (estimate.mass, kg) or a scale of the true ones, not both",
                    field="estimate.mass_scale",
                )

    @property
    def kinematic(self) -> bool:
        """Whether the controller has its own link lengths or muscle sites."""
        return self.length is not None or self.muscles is not None

    @property
    def com_points(self) -> tuple | None:
        """The centres of mass as [x, y, z] points in the link bodies' frames (m), or None."""
        return self.com if isinstance(self.com[0], tuple) else None

    def planar(self, arm: ArmParameters) -> tuple[tuple[float, float], tuple[float, float]]:
        """The believed masses (kg) and centre-of-mass distances (m) of the built-in arm ``arm``.

        ``mass_scale`` times ``arm.mass`` where it is given.

        Raises
        ------
        ParameterError
            For centres of mass given as points (a MuJoCo model's form).
        """
        if self.com_points is not None:
            raise ParameterError(
                "[x, y, z] points describe a MuJoCo model's bodies; the built-in arm's centres of mass "
                "are distances along its links (two numbers, m)",
                field="estimate.com",
            )
        if self.mass_scale is None:
            return self.mass, self.com
        return (self.mass_scale[0] * arm.mass[0], self.mass_scale[1] * arm.mass[1]), self.com


def _com(name: str, value):
    """Two numbers (m along each link), or two [x, y, z] points (m, a MuJoCo model's body frames)."""
    if (
        isinstance(value, (list, tuple, np.ndarray))
        and len(value) == 2
        and all(isinstance(v, (list, tuple, np.ndarray)) for v in value)
    ):
        points = []
        for i, v in enumerate(value):
            arr = np.asarray(v, dtype=float) if not any(isinstance(e, (str, bool)) for e in v) else None
            if arr is None or arr.shape != (3,) or not np.all(np.isfinite(arr)):
                raise ParameterError(f"expected a point [x, y, z] (m), got {v!r}", field=f"{name}[{i}]")
            points.append(tuple(float(a) for a in arr))
        return tuple(points)
    return pair(name, value)
