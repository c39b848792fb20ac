"""Scheduling of the full-model FDI bank: rho from the measured state and the nominal actuator outputs.

The full-model FDI model (:mod:`design.fdi.full_model`) is

    x' = A_ref x + rho * 1 + sum_g L_g v_g,    y = x,
    x = [V, alpha, beta, p, q, r, phi, theta],   rho = f(x, h, u) - A_ref x

with f the rigid-body equations of :mod:`models.rigid_body` (the plant's
own code) at the measured state and altitude and the nominal actuator
outputs u (thrust, six surfaces), and A_ref their Jacobian at the reference
trim. Each rho_i multiplies the fictitious input (held at 1) in row i of B:
the model is exact for the healthy aircraft, longitudinal and lateral
motion together (no wings-level assumption). The filter holds rho over a
communication step; A_ref x keeps the linear part inside the exact
zero-order hold.

:meth:`FullScheduling.rates_and_directions` gives what the scheduled
projection bank (:mod:`design.fdi.scheduled_projection`) needs instead: f
itself and the fault directions at the measured state, the columns of the
input Jacobian df/du. The FASER equations are affine in u (the aerodynamic
coefficients are K(alpha) z with the deflections entering z linearly, the
thrust adds to the body-x force), so a difference of f over a finite
change of one input is that column exactly (up to rounding), whatever the
step; :data:`DIRECTION_STEPS` are the steps used (for a model that is not
affine they would make a one-sided difference quotient).

**Rows, states and channels are data.** The innovation rows (``rows``,
default :data:`STATES`), the measured states f is evaluated at (``states``,
the order of every y argument; default the rows) and the fault channels
whose directions are computed (``channels``, default the aircraft's inputs)
are constructor arguments (a scheduled projection bank file's ``outputs``,
``states`` and ``channels``, :func:`bank_lists`), so the same code serves
FASER's full bank and a longitudinal bank of either aircraft (rows V,
alpha, q, theta; channels thrust and elevator). A rigid-body state that is
not measured is 0 in f (e.g. a symmetric-flight bank without beta, p, r,
phi). The input vector u is always the aircraft's whole actuator set,
``thrust`` and its surfaces in the data's order (:attr:`FullScheduling.inputs`;
FASER's is :data:`CHANNEL_INPUTS`); a channel is one of those names, and
its difference-quotient step is :func:`direction_step` (1 N for thrust,
0.01 rad for a surface: :data:`DIRECTION_STEPS` for FASER's seven).

May import: ``models`` only (the full-model FDI FMU carries this module).
"""
import math

from models.aircraft_data import load_aircraft
from models.rigid_body import IDX, RigidBodyModel, translational_gust

STATES = ("V", "alpha", "beta", "p", "q", "r", "phi", "theta")
STATE_UNITS = ("m/s", "rad", "rad", "rad/s", "rad/s", "rad/s", "rad", "rad")
CHANNEL_INPUTS = ("thrust", "elevator", "right_aileron", "left_aileron", "right_flap", "left_flap", "rudder")
KIND = "rigid-body-remainder"
#: input changes of the difference quotients of :meth:`FullScheduling.rates_and_directions` (N, rad)
DIRECTION_STEPS = (1.0, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01)
#: gust components (:data:`models.rigid_body.WIND_NAMES` 0-5: u, v, w in m/s, p, q, r in rad/s) and the gust
#: steps of the difference quotients of :meth:`FullScheduling.gust_directions` (the aerodynamics are smooth,
#: not affine, in the gust: the quotients differ from central differences by less than 1e-3 relative)
GUST_COMPONENTS = ("u", "v", "w", "p", "q", "r")
GUST_STEPS = (1e-3, 1e-3, 1e-3, 1e-4, 1e-4, 1e-4)
#: air-data changes (m/s, rad, rad) of the difference quotients of :meth:`FullScheduling.air_data_directions`
AIR_DATA_STEPS = (1e-3, 1e-4, 1e-4)
#: the air-data signals (relative to the gusting air), in the order of the ``air`` vectors below
AIR_DATA_INPUTS = ("air.V", "air.alpha", "air.beta")


def direction_step(channel):
    """Input change of the difference quotient of a channel's direction: 1 N for ``thrust``, 0.01 rad for a
    surface (:data:`DIRECTION_STEPS` for :data:`CHANNEL_INPUTS`)."""
    return 1.0 if channel == "thrust" else 0.01


def bank_lists(bank):
    """(rows, channels, states) of a scheduled projection bank file: its ``outputs`` (the innovation rows,
    default :data:`STATES`), ``channels`` (the fault channels whose directions are computed, default
    :data:`CHANNEL_INPUTS`: FASER's full bank files before these keys were data) and ``states`` (the measured
    states the bank takes, f is evaluated at; default the rows)."""
    rows = tuple(bank.get("outputs") or STATES)
    channels = tuple(bank.get("channels") or CHANNEL_INPUTS)
    states = tuple(bank.get("states") or rows)
    return rows, channels, states


def gust_wind(y, air, rows=STATES):
    """The wind input (9 floats, models.rigid_body.WIND_NAMES order) of the translational gust that the air data
    ``air`` (V_air m/s, alpha_air, beta_air rad, relative to the gusting air) shows at the measured state ``y``
    (``rows`` order, default :data:`STATES`; a state that is not a row is 0): body velocity minus air-relative
    velocity (models.rigid_body.translational_gust); the rotational gust and the steady wind 0."""
    if rows is STATES or tuple(rows[:3]) == ("V", "alpha", "beta"):
        V, alpha, beta = float(y[0]), float(y[1]), float(y[2])
    else:
        values = dict(zip(rows, y))
        V, alpha, beta = (float(values.get(s, 0.0)) for s in ("V", "alpha", "beta"))
    return translational_gust(V, alpha, beta, float(air[0]), float(air[1]), float(air[2])) + [0.0] * 6


class FullSchedulingError(ValueError):
    """A scheduling block or a signal the full-model scheduling cannot use; the message names it."""


class FullScheduling:
    """rho = f(x, h, u) - A_ref x for the full-model FDI bank, and f and the directions for a projection bank.

    Parameters
    ----------
    block : dict, the model file's ``scheduling`` block: ``kind`` (``rigid-body-remainder``),
        ``aircraft``, ``inertia_set`` (optional), ``A_ref`` (len(rows) x len(rows), rows and columns ``rows``;
        optional: only :meth:`values` uses it)
    rigid_body : RigidBodyModel of that aircraft, optional (default: built from the block's aircraft data;
        an FMU passes the one it shares between its instances)
    rows : sequence of str, the innovation rows (rigid-body state names, not ``h``), default :data:`STATES`
    channels : sequence of str, the fault channels whose directions :meth:`rates_and_directions` returns
        (names of :attr:`inputs`), default all of :attr:`inputs` (FASER's: :data:`CHANNEL_INPUTS`)
    states : sequence of str, the measured states y of every method (their order; must include V, alpha and
        the rows), default the rows; a rigid-body state that is not one is 0 in f

    Attributes
    ----------
    rows, channels, states : tuple of str; inputs : tuple of str, the actuator inputs u (``thrust`` and the aircraft's
    surfaces, the rigid body's input order)
    """

    def __init__(self, block, rigid_body=None, rows=STATES, channels=None, states=None):
        if block.get("kind") != KIND:
            raise FullSchedulingError(f"scheduling.kind: expected {KIND!r}, got {block.get('kind')!r}")
        try:
            self.rigid_body = rigid_body if rigid_body is not None else RigidBodyModel(
                load_aircraft(block["aircraft"], inertia_set=block.get("inertia_set")))
        except KeyError as err:
            raise FullSchedulingError(f"scheduling.{err.args[0]}: missing") from None
        self.block = block
        self.rows = tuple(rows)
        self.states = self.rows if states is None else tuple(states)
        surfaces = getattr(getattr(self.rigid_body, "data", None), "surfaces", None)
        self.inputs = ("thrust",) + tuple(surfaces) if surfaces is not None else CHANNEL_INPUTS
        self.channels = self.inputs if channels is None else tuple(channels)
        bad = [s for s in self.states if s not in IDX or s == "h"]
        if bad or len(set(self.states)) != len(self.states) or "V" not in self.states or "alpha" not in self.states:
            raise FullSchedulingError(f"states: expected distinct rigid-body states (not h) including V and alpha, "
                                      f"got {list(self.states)!r}")
        if not self.rows or len(set(self.rows)) != len(self.rows) or any(r not in self.states for r in self.rows):
            raise FullSchedulingError(f"outputs: expected distinct states of {', '.join(self.states)}, got "
                                      f"{list(self.rows)!r}")
        bad = [c for c in self.channels if c not in self.inputs]
        if not self.channels or bad or len(set(self.channels)) != len(self.channels):
            raise FullSchedulingError(f"channels: expected distinct inputs of {', '.join(self.inputs)}, got "
                                      f"{list(self.channels)!r}")
        self._channel_index = [self.inputs.index(c) for c in self.channels]
        self._steps = tuple(direction_step(c) for c in self.channels)
        n = len(self.rows)
        if "A_ref" in block:
            A = [[float(v) for v in row] for row in block["A_ref"]]
            if len(A) != n or any(len(row) != n for row in A):
                raise FullSchedulingError(f"scheduling.A_ref: expected {n} x {n}")
        else:
            A = None
        self.A_ref = A
        self._states = [IDX[s] for s in self.states]       # y -> x
        self._rows = [IDX[s] for s in self.rows]           # x -> the outputs
        self._h = IDX["h"]
        self._v = self.states.index("V")

    def with_lists(self, rows, channels, states=None):
        """This scheduling for other rows, channels and states (the same rigid body and block); itself when
        equal."""
        rows, channels = tuple(rows), tuple(channels)
        states = rows if states is None else tuple(states)
        if rows == self.rows and channels == self.channels and states == self.states:
            return self
        return FullScheduling(self.block, self.rigid_body, rows, channels, states)

    def gust_wind(self, y, air):
        """:func:`gust_wind` of a measured state in :attr:`states` order."""
        return gust_wind(y, air, self.states)

    def _check(self, y, h, u=None):
        if not (y[self._v] > 0.0 and all(math.isfinite(v) for v in y) and math.isfinite(h)
                and (u is None or all(math.isfinite(v) for v in u))):
            tail = "" if u is None else f", u={list(u)!r}"
            raise FullSchedulingError(f"scheduling: needs finite signals and V > 0, got y={list(y)!r}, h={h!r}"
                                      + tail)

    def values(self, y, h, u):
        """rho as a list of len(rows) floats.

        Parameters
        ----------
        y : sequence (len(states),), the measured state in :attr:`states` order (m/s, rad, rad/s)
        h : float, altitude (m)
        u : sequence (7,), thrust (N) and the surface deflections (rad), :attr:`inputs` order

        Raises
        ------
        FullSchedulingError
            V <= 0 or a non-finite signal, or no A_ref.
        """
        self._check(y, h)
        if self.A_ref is None:
            raise FullSchedulingError("scheduling.A_ref: missing (needed for rho)")
        x = self._state(y, h)
        f = self.rigid_body.rates(x, [float(v) for v in u])
        out = []
        for k, i in enumerate(self._rows):
            row = self.A_ref[k]
            out.append(f[i] - sum(a * v for a, v in zip(row, y)))
        return out

    def rates_and_directions(self, y, h, u, wind=None, full=False):
        """f(x, h, u) and the fault directions df/du at the measured state.

        Parameters
        ----------
        y : sequence (len(states),), the measured state in :attr:`states` order (m/s, rad, rad/s)
        h : float, altitude (m)
        u : sequence (7,), thrust (N) and the surface deflections (rad), :attr:`inputs` order
        wind : list of 9 floats or None, the wind input of the rigid-body equations (:meth:`gust_wind`: the
            translational gust the air data show); None: calm air
        full : bool, also return the rigid-body rates of all 12 states there (the ``base`` of
            :meth:`gust_directions` and :meth:`air_data_directions` at the same point and wind)

        Returns
        -------
        f : list of len(rows) floats, dx/dt of the rows (m/s^2, rad/s, rad/s^2)
        directions : list of len(channels) lists of len(rows) floats, one per channel (:attr:`channels`
            order): the column df/du_c (per N for thrust, per rad for a surface)
        f_full : list of 12 floats, only with ``full``: dx/dt of every rigid-body state

        Raises
        ------
        FullSchedulingError
            V <= 0 or a non-finite signal.
        """
        self._check(y, h, u)
        x = self._state(y, h)
        u = [float(v) for v in u]
        rows = self._rows
        f_full = self.rigid_body.rates(x, u, wind=wind)
        f = [f_full[i] for i in rows]
        directions = []
        for c, step in zip(self._channel_index, self._steps):
            du = list(u)
            du[c] += step
            g = self.rigid_body.rates(x, du, wind=wind)
            directions.append([(g[i] - f_full[i]) / step for i in rows])
        return (f, directions, f_full) if full else (f, directions)

    def _state(self, y, h):
        x = [0.0] * 12
        for i, v in zip(self._states, y):
            x[i] = float(v)
        x[self._h] = float(h)
        return x

    def gust_directions(self, y, h, u, wind=None, components=range(6), base=None):
        """The gust directions df/d(gust) at the measured state (the columns W of the wind's input).

        Parameters
        ----------
        y : sequence (len(states),), :attr:`states` order; h : float, m; u : sequence (7,), :attr:`inputs` order
        wind : list of 9 floats or None, the wind the directions are taken at (None: calm air)
        components : indices into :data:`GUST_COMPONENTS` (default all six)
        base : list of 12 floats or None, the rigid-body rates at (y, h, u) and ``wind`` when the caller has them
            (:meth:`rates_and_directions` with ``full``); None: computed here

        Returns
        -------
        list of len(components) lists of len(rows) floats (per m/s or per rad/s of gust): the difference quotient
        of the rigid-body rates with the gust component changed by its :data:`GUST_STEPS` entry and without
        """
        x = self._state(y, h)
        u = [float(v) for v in u]
        rows = self._rows
        f_full = self.rigid_body.rates(x, u, wind=wind) if base is None else base
        out = []
        for j in components:
            step = GUST_STEPS[j]
            w = [0.0] * 9 if wind is None else list(wind)
            w[j] += step
            g = self.rigid_body.rates(x, u, wind=w)
            out.append([(g[i] - f_full[i]) / step for i in rows])
        return out

    def air_data_directions(self, y, h, u, air, y_air=None, components=range(3), base=None):
        """df/d(air data) at the measured state, through the translational gust the air data show.

        Parameters
        ----------
        y : sequence (len(states),), :attr:`states` order; h : float, m; u : sequence (7,), :attr:`inputs` order
        air : sequence (3,), V_air (m/s), alpha_air, beta_air (rad) relative to the gusting air
        y_air : sequence (len(states),), the measured state the gust is reconstructed at (default y)
        components : indices into :data:`AIR_DATA_INPUTS` of the measured air data (default all three)
        base : list of 12 floats or None, the rigid-body rates at (y, h, u) and the wind :meth:`gust_wind` (y_air,
            air) when the caller has them; None: computed here

        Returns
        -------
        list of len(components) lists of len(rows) floats (per m/s, per rad): the difference quotients of f at
        the wind :meth:`gust_wind` (y_air, air) with each air-data entry changed by its :data:`AIR_DATA_STEPS`
        entry and without
        """
        x = self._state(y, h)
        u = [float(v) for v in u]
        rows = self._rows
        y_air = y if y_air is None else y_air
        f_full = self.rigid_body.rates(x, u, wind=self.gust_wind(y_air, air)) if base is None else base
        out = []
        for k in components:
            step = AIR_DATA_STEPS[k]
            a = [float(v) for v in air]
            a[k] += step
            g = self.rigid_body.rates(x, u, wind=self.gust_wind(y_air, a))
            out.append([(g[i] - f_full[i]) / step for i in rows])
        return out
