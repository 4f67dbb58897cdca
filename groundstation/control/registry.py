"""The laws of the mission files, one spec each (:data:`LAWS`), and what follows from it: validation, law
construction and the parameter table of docs/missions.md.

``validate_law_params(law, params, vehicle) -> dict`` returns the normalised parameters (defaults filled in,
numbers as float, ``px``/``pi`` resolved from ``vx``/``omega``) plus ``"warnings"`` (a list of strings, e.g. a
k2 below P̄_X/d in law 2.24, which Table 6.2 runs with) and raises :class:`LawParamError` for an unknown,
missing, extra, mistyped or out-of-range parameter or a violated stability condition of ch. 2.
``make_law(law, params, vehicle) -> PhaseLaw`` validates and builds one law object for one mission phase.
``parameter_table_markdown()`` is the table of docs/missions.md (a test compares them;
``python -m groundstation.control.registry`` prints it).

Units: gains k1, k2 in kg/s; ``k`` of the heading laws in 1/s (Ω̄ = −k θ̂, Π̄ = −J k θ̂); angles in rad unless
the name ends in ``_deg``; ``omega`` in rad/s; ``px`` in kg m/s, ``vx`` in m/s; ``pi`` in kg m²/s.
"""
from __future__ import annotations

from functools import partial

from . import laws
from .goto import GotoLaw
from .heading import FastHeadingLaw, HybridHeadingLaw, SmoothHeadingLaw
from .manual import ManualLaw
from .phase import (ConstantPiLaw, ConstantPxLaw, IdleLaw, ZeroVelocityLaw, TABLE_6_2_K2, TABLE_6_3_BETA,
                    TABLE_6_3_K2)
from .spec import REQUIRED, LawId, LawParamError, LawSpec, Param, Variant
from .state import VehicleParams
from .stop import StopLaw

__all__ = ["LAWS", "LAW_NAMES", "LawParamError", "law_spec", "make_law", "parameter_table_markdown",
           "validate_law_params"]


_VX_MAX_DEFAULT = 0.8   # m/s: the manual law's full-stick speed when neither vx_max nor px_max is given


def _gain(name: str, default, doc: str) -> Param:
    return Param(name, "pos", default, "kg/s", doc)


# ------------------------------------------------------------------ cross-parameter checks
def _check_beta(beta: float, p) -> None:
    """Law 2.30's local stability condition beta > J/(d^2 m) (eigenvalues of eq. 2.33)."""
    bmin = laws.reverse_beta_min(p)
    if not beta > bmin:
        raise LawParamError("beta", f"law 2.30 needs beta > J/(d^2 m) = {bmin:.4g}, got {beta:g}")


def _check_constant_px(out, given, p, warnings):
    if ("px" in out) == ("vx" in out):
        raise LawParamError("px", "give exactly one of px (kg m/s) or vx (m/s)")
    if "vx" in out:
        out["px"] = p.m * out.pop("vx")
    px = out["px"]
    if px == 0:
        raise LawParamError("px", "must be non-zero (use law zero_velocity for P̄x = 0)")
    form = out["form"]
    if px > 0:
        if "beta" in out:
            raise LawParamError("beta", "only for a reverse reference (law 2.30, P̄x < 0)")
        if form == "2.29":
            if "k2" in out:
                raise LawParamError("k2", "law 2.29 fixes k2 = P̄x/(2d); do not give it")
            out["k2"] = px / (2.0 * p.d)
        else:
            out.setdefault("k2", TABLE_6_2_K2)
            bound = laws.k2_bound_2_24(px, p)
            if out["k2"] <= bound:
                ev = laws.forward_linear_eigenvalues(p, px, out["k1"], out["k2"])
                warnings.append(
                    f"k2 = {out['k2']:g} <= P̄x/d = {bound:.3g}: law 2.24's global Lyapunov proof (eq. 2.23) "
                    f"does not hold; locally stable (linearised eigenvalues max Re = {max(ev.real):.3g})")
    else:
        if form != "2.24":
            raise LawParamError("form", "law 2.29 is for P̄x > 0 only")
        out.setdefault("k2", TABLE_6_3_K2)
        out.setdefault("beta", TABLE_6_3_BETA)
        _check_beta(out["beta"], p)


def _check_constant_pi(out, given, p, warnings):
    if ("pi" in out) == ("omega" in out):
        raise LawParamError("pi", "give exactly one of pi (kg m^2/s) or omega (rad/s)")
    if "omega" in out:
        out["pi"] = p.J * out.pop("omega")
    if out["pi"] == 0:
        raise LawParamError("pi", "must be non-zero (use law zero_velocity to stop)")


def _check_manual(out, given, p, warnings):
    if "vx_max" in out and "px_max" in out:
        raise LawParamError("px_max", "give at most one of px_max (kg m/s) or vx_max (m/s)")
    if "vx_max" in out:
        out["px_max"] = p.m * out.pop("vx_max")
    out.setdefault("px_max", p.m * _VX_MAX_DEFAULT)
    out.setdefault("beta", TABLE_6_3_BETA)
    _check_beta(out["beta"], p)


# ------------------------------------------------------------------ the specs
_TAU = Param("stillness_tau_s", "nonneg", None, "s",
             "eq. 2.48's stillness test also on velocities low-passed with this time constant", default_doc="0 (off)")
_SMOOTH = (
    Param("k", "pos", 1.0, "1/s", "Ω_ref = −k θ̂ near the target"),
    Param("omega", "pos", 1.5, "rad/s", "largest |Ω_ref| (tanh saturation)"),
    Param("k_omega", "pos", None, "1/s", "rate servo gain, Π̇ = −k_ω (Π − Π_ref)", default_doc="4 k"),
    _gain("k1", 6.0, "P_X servo gain"),
    Param("gamma", "nonneg", 10.0, "s/m", "sculling gain: P_X → γ c Ω"),
    Param("v_dump_max", "pos", 0.5, "m/s", "largest |V_X| of the sculling"),
    Param("f_max", "nonneg", 2.0, "N", "|F| clipped to this (0: no clip)"),
)
def _rate_servo(k1_name: str, k_omega, k1, gamma, v_dump_max, side_hysteresis_N) -> tuple:
    """The parameters of :class:`~.heading.RateServo` (the fast heading law's and the stop law's terminal mode)."""
    return (Param("k_omega", "pos", k_omega, "1/s", "rate servo gain, Π̇ = −J k_ω (Ω − Ω_ref)"),
            _gain(k1_name, k1, "P_X servo gain"),
            Param("gamma", "nonneg", gamma, "s/m", "sculling gain: P_X → γ c Ω"),
            Param("v_dump_max", "pos", v_dump_max, "m/s", "largest |V_X| of the sculling"),
            Param("cone_deg", "pos", 23.0, "deg", "the rudder's cone (torque first)", below=90.0),
            Param("f_rev_lat", "nonneg", 0.3, "N", "lateral requests beyond this are served forward"),
            Param("side_hysteresis_N", "nonneg", side_hysteresis_N, "N", "fan-side hysteresis on F_X"))


_FAST = (
    Param("k", "pos", 3.0, "1/s", "slope of the braking-curve rate reference at the target"),
    Param("omega", "pos", 3.0, "rad/s", "largest |Ω_ref|"),
    Param("alpha", "pos", 1.5, "rad/s²", "deceleration of the braking curve"),
    Param("latch_deg", "nonneg", 30.0, "deg", "the error is re-wrapped only beyond 180° + this"),
    Param("f_max", "nonneg", 2.0, "N", "|F| clipped to this (0: no clip)"),
    Param("omega_tau_s", "nonneg", 0.0, "s", "the law acts on Ω low-passed with this time constant",
          default_doc="0 (off)"),
    Param("vx_band", "nonneg", 0.0, "m/s", "the P_X servo leaves |V_X − γcΩ/m| up to this alone (the fan keeps "
          "its side)", default_doc="0 (off)"),
    Param("hold_deg", "nonneg", 0.0, "deg", "`omega_tau_s`, `k_omega_hold` and `k_hold` apply fully within this "
          "|θ̂| (and |Ω| < k_hold × it), not beyond twice it", default_doc="0: everywhere"),
    Param("k_omega_hold", "pos", None, "1/s", "the rate servo's gain near the target (`hold_deg`)",
          default_doc="`k_omega`"),
    Param("k_hold", "pos", None, "1/s", "the reference's slope `k` near the target (`hold_deg`)",
          default_doc="`k`"),
    Param("reverse_below_N", "nonneg", 0.0, "N", "reverse thrust only for F_X requests below −this (else the "
          "request goes on the forward cone's edge)", default_doc="0 (any F_X < 0)"),
) + _rate_servo("k1", 6.0, 6.0, 10.0, 0.5, 0.1)


def _goto(vehicle, **q):
    """The waypoint law, with the smooth heading law's own parameters for its turns."""
    smooth = {p.name: p.default for p in law_spec("heading").variant("smooth").params}
    return GotoLaw(vehicle, smooth=smooth, **q)


LAWS = (
    LawSpec("zero_velocity", "the thesis's zero-velocity law", "2.16",
            (_gain("k1", 1.0, "F_X gain"), _gain("k2", 2.5, "F_Y gain")),
            (LawId.ZERO_VELOCITY,), ZeroVelocityLaw),
    LawSpec("constant_px", "constant forward or reverse momentum", "2.24, 2.29, 2.30",
            (Param("px", "float", None, "kg m/s", "reference P̄_X, ≠ 0 (or `vx`)"),
             Param("vx", "float", None, "m/s", "reference V̄_X (or `px`)"),
             _gain("k1", 1.0, "F_X gain"),
             Param("k2", "pos", None, "kg/s", "F_Y gain; k2 ≤ P̄_X/d is a warning (locally stable)",
                   default_doc=f"{TABLE_6_2_K2:g} forward (Table 6.2), {TABLE_6_3_K2:g} reverse (Table 6.3); "
                               "P̄_X/(2d) with form 2.29"),
             Param("beta", "pos", None, "", "law 2.30 only (P̄_X < 0), > J/(d²m)",
                   default_doc=f"{TABLE_6_3_BETA:g} (Table 6.3)"),
             Param("form", "str", "2.24", "", "law 2.24 or 2.29 for P̄_X > 0", choices=("2.24", "2.29"))),
            (LawId.CONSTANT_PX, LawId.CONSTANT_PX_REVERSE), ConstantPxLaw, _check_constant_px),
    LawSpec("constant_pi", "constant angular momentum after a stop (V < ε of eq. 2.48)", "2.16, 2.39, 2.48",
            (Param("pi", "float", None, "kg m²/s", "reference Π̄, ≠ 0 (or `omega`)"),
             Param("omega", "float", None, "rad/s", "reference Ω̄ (or `pi`)"),
             _gain("k1", 0.5, "F_X gain"), _gain("k2", 3.5, "F_Y gain")),
            (LawId.CONSTANT_PI,), ConstantPiLaw, _check_constant_pi),
    LawSpec("heading", "turn to a heading and hold it (§2.3.3's hybrid laws, and ours)", "§2.3.3",
            (Param("variant", "str", "bang_bang", "", "which heading law",
                   choices=("bang_bang", "proportional", "smooth", "fast")),
             Param("heading", "float", REQUIRED, "rad", "the heading θ̄"),
             Param("tolerance_deg", "pos", 1.0, "deg", "pointing tolerance δ", below=180.0)),
            (LawId.HEADING,),
            variants=(
                Variant("bang_bang", "the six-step algorithm: Π̄ = ∓J ω", (
                    Param("omega", "pos", 1.5, "rad/s", "turn rate |Ω̄| of law 2.39"),
                    _gain("k1", 1.0, "F_X gain of laws 2.16/2.39"), _gain("k2", 2.5, "F_Y gain of laws 2.16/2.39"),
                    _TAU), partial(HybridHeadingLaw, variant="bang_bang")),
                Variant("proportional", "the nine-step algorithm: Π̄ = −J k θ̂, re-provisioned (eq. 2.62-2.70)", (
                    Param("k", "pos", 1.0, "1/s", "Ω̄ = −k θ̂"),
                    _gain("k1", 1.0, "F_X gain of laws 2.16/2.39"), _gain("k2", 2.5, "F_Y gain of laws 2.16/2.39"),
                    _TAU), partial(HybridHeadingLaw, variant="proportional")),
                Variant("smooth", "ours: no modes, rate servo on −ω tanh(k θ̂/ω), sculling", _SMOOTH,
                        SmoothHeadingLaw),
                Variant("fast", "ours: braking-curve rate reference, torque first", _FAST, FastHeadingLaw),
            )),
    LawSpec("goto", "waypoints: the six-step algorithm, or ours (`direct`)", "§2.3.1, 2.16, 2.24, 2.30",
            (Param("waypoints", "waypoints", REQUIRED, "m, m, rad", "`[[x, y], [x, y, heading], ...]`"),
             Param("variant", "str", "direct", "", "the thesis's algorithm or ours", choices=("six_step", "direct")),
             Param("tolerance_m", "pos", 0.1, "m", "position tolerance"),
             Param("tolerance_deg", "pos", 3.0, "deg", "heading tolerance"),
             Param("speed", "pos", 0.4, "m/s", "cruise speed"),
             Param("omega", "pos", 1.5, "rad/s", "turn rate"),
             Param("align_miss", "pos", None, "", "direct: align only as finely as a sideways miss of this × "
                   "`tolerance_m` needs (at least `tolerance_deg`, at most 30°)", default_doc="off"),
             Param("approach_k", "pos", 0.4, "1/s", "the move's speed near the aim: this × the distance (at most "
                   "`speed`)"),
             Param("pass_m", "pos", None, "m", "a waypoint without a heading counts as reached once the estimate "
                   "came this close", default_doc="off"),
             Param("stop_vx", "pos", None, "m/s", "the stop before a turn ends once the speed along X is "
                   "below this",
                   default_doc="off: V below that of 0.02 m/s"),
             Param("align_omega", "pos", None, "rad/s", "direct: the alignment turn counts as stopped below this "
                   "low-passed |Ω|", default_doc="0.05"),
             Param("align_settle_s", "nonneg", None, "s", "direct: … and as done after this long inside its "
                   "tolerance", default_doc="0.5"),
             Param("straight_m", "pos", None, "m", "direct: a miss after a stop within this across the heading is "
                   "corrected by a straight hop (forward or reverse), no turn in place", default_doc="off"),
             Param("correct_omega", "pos", None, "rad/s", "direct: a correction's alignment turn is done at its "
                   "first step inside its tolerance with |Ω| below this (no settling)", default_doc="off"),
             _gain("k1", 1.0, "F_X gain of law 2.16 (hold, six_step turns)"),
             _gain("k2", 2.5, "F_Y gain of law 2.16")),
            (LawId.GOTO,), _goto),
    LawSpec("manual", "pilot in the loop (MANUAL_CONTROL axes → references)", "ch. 7, 2.24, 2.30, 2.39",
            (Param("vx_max", "pos", None, "m/s", "full stick forward (or `px_max`)"),
             Param("px_max", "pos", None, "kg m/s", "full stick forward (or `vx_max`)",
                   default_doc=f"m · {_VX_MAX_DEFAULT:g} m/s"),
             Param("omega_max", "pos", 1.5, "rad/s", "full stick yaw"),
             Param("deadband", "nonneg", 0.05, "", "fraction of full stick", below=1.0),
             Param("timeout_s", "pos", 0.5, "s", "older inputs count as released"),
             _gain("k1", 1.5, "F_X gain"), _gain("k2", 2.5, "F_Y gain"),
             Param("beta", "pos", None, "", "β of law 2.30 in reverse, > J/(d²m)",
                   default_doc=f"{TABLE_6_3_BETA:g} (Table 6.3)"),
             Param("k", "pos", 1.0, "1/s", "heading hold gain")),
            (LawId.MANUAL,), ManualLaw, _check_manual),
    LawSpec("stop", "ours: law 2.16, then a terminal mode that knows the dead zone, then rest",
            "2.16, then ours",
            (_gain("k1", 1.0, "F_X gain of law 2.16 (mode brake)"), _gain("k2", 2.5, "F_Y gain of law 2.16"),
             Param("omega_terminal", "pos", 0.5, "rad/s", "brake → terminal below this |Ω|"),
             Param("vx_terminal", "pos", 0.1, "m/s", "… and below this |V_X|"),
             Param("omega_scull", "pos", 0.5, "rad/s", "terminal turn rate at |c| ≥ c_full"),
             Param("c_full", "pos", 0.05, "kg m²/s", "c of the full terminal rate"),
             Param("c_tol", "nonneg", 0.002, "kg m²/s", "|c| counted as gone"),
             Param("tau_s", "pos", 0.5, "s", "low-pass of Ω, V, c for the mode tests"),
            ) + _rate_servo("k1_servo", 4.0, 6.0, 30.0, 0.1, 0.3) + (
             Param("omega_rest", "pos", 0.02, "rad/s", "terminal → rest below this |Ω|"),
             Param("v_rest", "pos", 0.008, "m/s", "… and this |V_X|, |V_Y|"),
             Param("trim_window_s", "nonneg", 0.0, "s", "rest: trim pulses after this long of running means",
                   default_doc="0 (off)"),
             Param("trim_omega", "pos", 0.01, "rad/s", "rest: trim a mean |Ω| above this"),
             Param("trim_v", "pos", 0.005, "m/s", "rest: trim a mean |V_X| above this"),
             Param("trim_force_N", "pos", 0.1, "N", "rest: the trim pulse's force"),
             Param("trim_lag_s", "nonneg", 0.0, "s", "rest: the trim pulse this much longer (the fan's lag)"),
             Param("trim_settle_s", "nonneg", 0.4, "s", "rest: the means start this long after a pulse"),
             Param("c_tau_s", "nonneg", 0.0, "s", "c filtered with its model ċ = −d m V_X Ω (eq. 2.10), this "
                   "time constant", default_doc="0 (off: c low-passed with `tau_s`)"),
             Param("c_resume", "nonneg", 0.0, "kg m²/s", "once c was within `c_tol`, counted as gone up to this",
                   default_doc="0 (`c_tol`)"),
             Param("rest_exit", "pos", 2.0, "", "rest → terminal above this many times the rest thresholds and "
                   "`c_tol`")),
            (LawId.ZERO_VELOCITY,), StopLaw),
    LawSpec("idle", "no force: the fan stopped, the rudder centred (a still craft, e.g. while the INS aligns)",
            "none", (), (LawId.NONE,), IdleLaw),
)
LAW_NAMES = tuple(s.name for s in LAWS)
_BY_NAME = {s.name: s for s in LAWS}


def law_spec(law: str) -> LawSpec:
    """The spec of ``law``, or :class:`LawParamError` on field ``law``."""
    try:
        return _BY_NAME[law]
    except KeyError:
        raise LawParamError("law", f"unknown law {law!r} (known: {', '.join(LAW_NAMES)})") from None


def validate_law_params(law: str, params: dict, vehicle) -> dict:
    """Check and normalise the parameters of ``law`` (see the module doc).  ``vehicle`` is the parsed vehicle
    file (its ``[body]`` gives m, d, J for the stability conditions)."""
    spec = law_spec(law)
    if not isinstance(params, dict):
        raise LawParamError(law, "parameters must be a table")
    p = VehicleParams.from_vehicle(vehicle)
    params = {k: v for k, v in params.items() if k != "warnings"}
    variant = None
    if spec.variants:
        vp = spec.params[0]
        variant = vp.check(params.get("variant", vp.default))
    allowed = spec.params_of(variant)
    names = {q.name for q in allowed}
    for k in params:
        if k not in spec.all_names():
            allowed = f"allowed: {', '.join(spec.all_names())}" if spec.all_names() else "it takes none"
            raise LawParamError(k, f"unknown parameter for law {law!r} ({allowed})")
        if k not in names:
            raise LawParamError(k, f"not a parameter of the {variant} {law} law (its own: "
                                   f"{', '.join(q.name for q in allowed)})")
    out: dict = {}
    for q in allowed:
        if q.name in params:
            out[q.name] = q.check(params[q.name])
        elif q.default is REQUIRED:
            raise LawParamError(q.name, f"missing (required by law {law!r})")
        elif q.default is not None:
            out[q.name] = q.default
    warnings: list[str] = []
    if spec.check is not None:
        spec.check(out, params, p, warnings)
    out["warnings"] = warnings
    return out


def make_law(law: str, params: dict, vehicle):
    """A fresh PhaseLaw for one phase (validates ``params`` first)."""
    spec = law_spec(law)
    q = validate_law_params(law, params, vehicle)
    q.pop("warnings", None)
    if spec.variants:
        return spec.variant(q.pop("variant")).factory(vehicle, **q)
    return spec.factory(vehicle, **q)


def parameter_table_markdown() -> str:
    """The laws' parameter table of docs/missions.md (one row per parameter), from :data:`LAWS`."""
    rows = ["| law | parameter | unit | default | check | meaning |", "|---|---|---|---|---|---|"]

    def add(label, params):
        for q in params:
            rows.append(f"| {label} | `{q.name}` | {q.unit} | {q.default_text()} | {q.check_doc()} | {q.doc} |")
            label = ""

    for s in LAWS:
        rows.append(f"| **`{s.name}`** ({s.equations}) | | | | | {s.doc} |")
        add("", s.params)
        for v in s.variants:
            add(f'`variant = "{v.name}"`', v.params)
    return "\n".join(rows) + "\n"


if __name__ == "__main__":
    print(parameter_table_markdown(), end="")
