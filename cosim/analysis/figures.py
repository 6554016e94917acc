"""The figures a run reports, computed from its recording with :mod:`cosim.analysis.metrics`.

The config's ``[metrics]`` table says which signals to use::

    [metrics]
    f1 = 50.0                        # Hz, fundamental
    periods = 5                      # steady-state window: the last N whole periods
    current = "plant.ia"             # -> thd_h50_pct, thd_full_pct, i1_A, f1_measured_hz
    reference = "ctrl.ia_ref"        # with current -> es_rms_A, i1_err_pct, phase_err_deg
    reference_sine = [10.0, 50.0, 0.0]  # optional: the continuous reference instead (below)
    voltage = "plant.van"            # -> thd_h50_v_pct, thd_full_v_pct
    turn_on_counters = ["plant.n_on_S1", ...]     # -> fsw_device_hz
    commutation_counters = ["plant.n_com_S1", ...]  # -> commutations_device_hz
    gate_signals = ["ctrl.Sa", "ctrl.Sb", "ctrl.Sc"]  # -> fsw_gates_hz: from the recorded
                                     #    leg states, for a plant without counters

``reference`` is whatever the recording holds: for our controllers the reference as the
controller saw it, held over each sample. That staircase lags the sinusoid by half a
sample, an error of up to 2 pi f1 Ts I_ref (0.31 A at 100 us, 10 A, 50 Hz): as large as
the tracking error of a good controller. ``reference_sine = [amplitude, frequency,
phase]`` gives the continuous reference ``A sin(2 pi f t + phase)`` instead, evaluated at
the record times; the tracking figures then use it, and ``es_held_rms_A`` still reports
the error against the recorded reference. Three optional sub-tables cover drives (paper 000)::

    [metrics.step]                   # a step response (settling_s, overshoot_*_pct)
    signal = "plant.Te"
    at = 0.02                        # s, when the reference steps
    initial = 15.0                   # value before and after the step
    final = -25.0
    band = 0.05                      # settling band, fraction of |final - initial|
    [metrics.mode]                   # a controller's operating mode (an Integer output)
    signal = "ctrl.mode"             # -> time_mode<N>_s (whole run), mode_changes,
                                     #    mode_changes_window (steady window)
    [metrics.means]                  # means over the steady window: key -> signal
    fsw_meas_hz = "ctrl.fsw"
    [metrics.rms]                    # RMS over the steady window, likewise
    [metrics.peak]                   # largest magnitude over the steady window, likewise
    [metrics.rmse]                   # RMS error: key -> [signal, value or signal (, factor)]
    te_rmse_Nm = ["plant.Te", 20.0]  # a factor scales the reference: ["a.y", "b.y_ref", -1.0]
    [metrics.peak_run]               # largest magnitude over the whole run (transients)
    [metrics.rmse_run]               # RMS error over the whole run, as [metrics.rmse]
    [metrics.fsw]                    # turn-ons per device per second of a group of counters
    fsw_machine_hz = ["plant.n_on_S1", "plant.n_on_S2"]

and for multilevel converters (paper 001)::

    switching_base_hz = 50.0         # -> commutations_device_pu: all commutations per device
                                     #    per second in p.u. of this frequency (the ASFS)
    [metrics.fundamentals]           # fundamental amplitude / base over the window
    vc1_pu = ["plant.v_c1", 30.0]    # -> vc1_pu
    [metrics.harmonics]              # peak amplitude of one harmonic over the window
    ia_h5_A = ["plant.ia", 5]        # -> ia_h5_A: the 5th (250 Hz at f1 = 50 Hz)
    [metrics.rate_fundamentals]      # fundamental amplitude of a cumulative signal's mean
    dead1_V = "plant.dead_an"        # rate over each record interval (an integral's mean)
    [metrics.thd_of]                 # more THDs: key -> signal
    vo = "plant.v_o"                 # -> thd_vo_h50_pct, thd_vo_full_pct
    [metrics.response]               # response to a reference step
    signal = "plant.i_f"
    reference = "ctrl.i_ref"         # a signal, or a number (a constant set-point)
    at = 0.105                       # s
    band = 0.15                      # -> response_s: the last exit of |signal - reference|
                                     #    (averaged over `average` s, default 0) from the band
    rule = "last"                    # or "first": the first entry into the band

Every figure of the main table is over the same window, so THD, e_s and switching frequency describe the
same steady state. ``f1_measured_hz`` is the current's actual fundamental frequency in the window
(:func:`cosim.analysis.metrics.fundamental_frequency`); when it is off ``f1`` enough for the fundamental's own
leakage to inflate a THD (a free-running machine whose speed drifts), that THD is None with the reason
under ``metric_errors`` (the drift rule of :mod:`cosim.analysis.metrics`). Keys end in their unit, as in every ``run.json``.
"""
from __future__ import annotations

import math

import numpy as np

from cosim.analysis import metrics as m
from cosim.engine.config import known_keys
from cosim.engine.errors import ConfigError

SIGNALS = ("current", "reference", "voltage")
COUNTERS = ("turn_on_counters", "commutation_counters", "gate_signals")
#: What a run's ``metrics`` holds beside the figures (``cosim.experiment`` adds them): the
#: run's facts, not figures of what it computed.
RUN_FACTS = frozenset({"sim_s", "wall_s", "record_step_s"})

KNOWN = {"f1", "periods", "max_harmonic", "reference_sine", "step", "mode", "means",
         "switching_base_hz", "fundamentals", "harmonics", "rate_fundamentals", "thd_of", "response",
         "rms", "peak",
         "rmse", "fsw", "peak_run", "rmse_run",
         *SIGNALS, *COUNTERS}
_STEP_KEYS = {"signal", "at", "initial", "final", "band"}


def references(spec: dict, file: str) -> list[tuple[str, str, str]]:
    """(key, instance, variable) of every signal the metrics need, for config validation."""
    known_keys(spec, KNOWN, file, "metrics")
    _check_top_level(spec, file)
    out = []
    for key in SIGNALS:
        if key in spec:
            out.append((f"metrics.{key}", spec[key]))
    for key in COUNTERS:
        v = spec.get(key, [])
        if not isinstance(v, list):
            raise ConfigError("expected a list of 'instance.variable'", file, f"metrics.{key}")
        out += [(f"metrics.{key}[{i}]", r) for i, r in enumerate(v)]
    step = spec.get("step")
    if step is not None:
        if not isinstance(step, dict) or not {"signal", "at", "initial", "final"} <= set(step) \
                or set(step) - _STEP_KEYS:
            raise ConfigError("expected signal, at, initial, final (and band)", file, "metrics.step")
        for k in ("at", "initial", "final", "band"):
            if k in step and (isinstance(step[k], bool) or not isinstance(step[k], (int, float))):
                raise ConfigError(f"expected a number, got {step[k]!r}", file, f"metrics.step.{k}")
        out.append(("metrics.step.signal", step["signal"]))
    mode = spec.get("mode")
    if mode is not None:
        if not isinstance(mode, dict) or set(mode) != {"signal"}:
            raise ConfigError("expected signal = 'instance.variable'", file, "metrics.mode")
        out.append(("metrics.mode.signal", mode["signal"]))
    for key, value in spec.get("fundamentals", {}).items():
        if not (isinstance(value, list) and len(value) == 2 and isinstance(value[0], str)
                and isinstance(value[1], (int, float)) and value[1] > 0):
            raise ConfigError(f"expected ['instance.variable', base > 0], got {value!r}", file,
                              f"metrics.fundamentals.{key}")
        out.append((f"metrics.fundamentals.{key}", value[0]))
    for key, value in spec.get("harmonics", {}).items():
        if not (isinstance(value, list) and len(value) == 2 and isinstance(value[0], str)
                and isinstance(value[1], int) and not isinstance(value[1], bool) and value[1] >= 1):
            raise ConfigError(f"expected ['instance.variable', harmonic order, an integer >= 1], "
                              f"got {value!r}", file, f"metrics.harmonics.{key}")
        out.append((f"metrics.harmonics.{key}", value[0]))
    out += [(f"metrics.thd_of.{k}", v) for k, v in spec.get("thd_of", {}).items()]
    out += [(f"metrics.rate_fundamentals.{k}", v) for k, v in spec.get("rate_fundamentals", {}).items()]
    for table in ("rms", "peak", "peak_run"):
        out += [(f"metrics.{table}.{k}", v) for k, v in spec.get(table, {}).items()]
    for table in ("rmse", "rmse_run"):
        for key, value in spec.get(table, {}).items():
            if not (isinstance(value, list) and len(value) in (2, 3) and isinstance(value[0], str)
                    and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value[2:])):
                raise ConfigError("expected ['instance.variable', reference value or signal "
                                  f"(, factor on the reference)], got {value!r}", file,
                                  f"metrics.{table}.{key}")
            out.append((f"metrics.{table}.{key}", value[0]))
            if isinstance(value[1], str):
                out.append((f"metrics.{table}.{key}", value[1]))
    for key, value in spec.get("fsw", {}).items():
        if not isinstance(value, list):
            raise ConfigError("expected a list of turn-on counters", file, f"metrics.fsw.{key}")
        out += [(f"metrics.fsw.{key}[{i}]", r) for i, r in enumerate(value)]
    resp = spec.get("response")
    if resp is not None:
        if not isinstance(resp, dict) or not {"signal", "at", "band"} <= set(resp) \
                or ("reference" in resp) == ("reference_sine" in resp):
            raise ConfigError("expected signal, at, band and one of reference or reference_sine "
                              "(and average, rule)", file, "metrics.response")
        out.append(("metrics.response.signal", resp["signal"]))
        if isinstance(resp.get("reference"), str):
            out.append(("metrics.response.reference", resp["reference"]))
        elif "reference" in resp and (isinstance(resp["reference"], bool)
                                      or not isinstance(resp["reference"], (int, float))):
            raise ConfigError(f"expected 'instance.variable' or a number, got {resp['reference']!r}",
                              file, "metrics.response.reference")
    means = spec.get("means", {})
    if not isinstance(means, dict):
        raise ConfigError("expected a table of key = 'instance.variable'", file, "metrics.means")
    out += [(f"metrics.means.{k}", v) for k, v in means.items()]
    refs = []
    for key, r in out:
        if not isinstance(r, str) or "." not in r:
            raise ConfigError(f"expected 'instance.variable', got {r!r}", file, key)
        refs.append((key, *r.split(".", 1)))
    rs = spec.get("reference_sine")
    if rs is not None and (not isinstance(rs, list) or len(rs) != 3
                           or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in rs)):
        raise ConfigError(f"expected [amplitude, frequency_hz, phase_rad], got {rs!r}", file,
                          "metrics.reference_sine")
    if spec and ("f1" not in spec or "periods" not in spec):
        raise ConfigError("expected f1 (Hz) and periods (whole fundamental periods)", file, "metrics")
    return refs


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _check_top_level(spec: dict, file: str) -> None:
    """The top-level numbers of ``[metrics]`` and the types of its tables: a bad one is a
    config error before the run, not a run whose every figure is None."""
    if "f1" in spec and not (_number(spec["f1"]) and spec["f1"] > 0):
        raise ConfigError(f"expected the fundamental frequency in Hz, a finite number > 0, got "
                          f"{spec['f1']!r:.60}", file, "metrics.f1")
    for key, least, what in (("periods", 1, "the steady window in whole fundamental periods"),
                             ("max_harmonic", 2, "the highest harmonic order a THD counts")):
        v = spec.get(key)
        if key in spec and not (isinstance(v, int) and not isinstance(v, bool) and v >= least):
            raise ConfigError(f"expected {what}, a whole number >= {least}, got {v!r:.60}", file,
                              f"metrics.{key}")
    if "switching_base_hz" in spec and not (_number(spec["switching_base_hz"])
                                            and spec["switching_base_hz"] > 0):
        raise ConfigError(f"expected a frequency in Hz, a finite number > 0, got "
                          f"{spec['switching_base_hz']!r:.60}", file, "metrics.switching_base_hz")
    for key in ("fundamentals", "harmonics", "rate_fundamentals", "thd_of", "rms", "peak", "peak_run", "rmse",
                "rmse_run", "fsw"):
        if key in spec and not isinstance(spec[key], dict):
            raise ConfigError(f"expected a [metrics.{key}] table, got {spec[key]!r:.60}", file,
                              f"metrics.{key}")


def compute(spec: dict, columns: list[str], data: np.ndarray, whole=None) -> dict:
    """Figures of one run from its recording (columns as in results.csv, time first).

    ``data`` holds the record's rows, or only its last rows (from some row before the
    steady-state window on) when ``whole = (columns, data)`` gives every row of the
    columns the figures over the whole run read (time first): a long run's record is then
    read back by the window, not whole (:func:`whole_run_signals`).

    A figure that cannot be computed (a THD of a signal with no fundamental, say) is None,
    with the reason under ``metric_errors``: the other figures are still reported.
    """
    if not spec:
        return {}
    if data.shape[0] < 2:  # a run shorter than its record step: say so, do not stay silent
        return {"metric_errors": {"all": f"the record holds {data.shape[0]} row(s): no figure can "
                                         "be computed (is a step longer than the run?)"}}
    run = _Figures(spec, columns, data, whole)
    for part in (run.current, run.voltage, run.switching, run.multilevel, run.response,
                 run.window_tables, run.run_tables, run.step, run.mode):
        part()
    if run.errors:
        run.out["metric_errors"] = run.errors
    return run.out


def whole_run_signals(spec: dict) -> list[str]:
    """The signals the figures read over the whole run, not the steady window only."""
    names = []
    resp = spec.get("response") or {}
    names += [resp["signal"]] if resp else []
    names += [resp["reference"]] if isinstance(resp.get("reference"), str) else []
    names += list(spec.get("peak_run", {}).values())
    for sig, ref, *_ in spec.get("rmse_run", {}).values():
        names += [sig] + ([ref] if isinstance(ref, str) else [])
    names += [spec["step"]["signal"]] if spec.get("step") else []
    names += [spec["mode"]["signal"]] if spec.get("mode") else []
    return list(dict.fromkeys(names))


def _counted(rows, duration):
    """Turn-ons per device per second from event counters: their first and last row."""
    return m.switching_frequency(rows[0], rows[-1], duration)


class _Figures:
    """One computation of :func:`compute`: the window over the rows at hand, the whole
    run's columns, the figures and the reasons of those left out, each kind in a part."""

    def __init__(self, spec, columns, data, whole):
        self.spec, self.data = spec, data
        self.col = {c: i for i, c in enumerate(columns)}
        wcols, self.wdata = whole if whole is not None else (columns, data)
        self.wcol = {c: i for i, c in enumerate(wcols)}
        self.t_all = self.wdata[:, 0]
        self.dt = m.sample_interval(self.t_all)
        self.t = data[:, 0]
        self.f1, self.H = spec["f1"], spec.get("max_harmonic", 50)
        self.out: dict = {}
        self.errors: dict = {}
        self.no_window = None   # why there is no steady window (then every figure over it says so)
        try:
            self.w_all = m.steady_window(self.t_all, spec["f1"], spec["periods"])
        except m.MetricError as e:
            self.no_window, self.w_all = str(e), None
            self.w = None
            return
        first = len(self.t_all) - len(data)  # data holds the rows from this one on
        if first < 0 or first > self.w_all.start:
            raise m.MetricError(f"the rows given start after the steady window (row {first} > "
                                f"{self.w_all.start})")
        self.w = slice(self.w_all.start - first, self.w_all.stop - first)
        self.out["window_s"] = [float(self.t[self.w.start]), float(self.t[-1])]

    def put(self, names, fn, *args):
        try:
            values = fn(*args)
        except m.MetricError as e:
            values = (None,) * len(names)
            for n in names:
                self.errors[n] = str(e)
        if len(names) == 1:
            values = (values,) if not isinstance(values, tuple) else values
        for n, v in zip(names, values):
            self.out[n] = None if v is None else float(v)

    def x(self, name):       # a signal over the steady window
        if self.no_window:
            raise m.MetricError(self.no_window)
        return self.data[self.w, self.col[name]]

    def rate(self, name):    # a cumulative signal's mean rate over each interval of the window
        if self.no_window:
            raise m.MetricError(self.no_window)
        if self.w.start < 1:
            raise m.MetricError(f"{name}: the window starts at the first row; a rate needs the row before")
        x = self.data[self.w.start - 1:self.w.stop, self.col[name]]
        return np.diff(x) / self.dt

    def whole(self, name):   # a signal over the whole run
        return self.wdata[:, self.wcol[name]]

    def current(self):
        spec, put, dt, f1, H = self.spec, self.put, self.dt, self.f1, self.H
        if "current" not in spec:
            return
        names = ["thd_h50_pct", "thd_full_pct", "i1_A", "f1_measured_hz"]
        if "reference" in spec or "reference_sine" in spec:
            names += (["es_held_rms_A"] if "reference" in spec and "reference_sine" in spec else []) + [
                "es_rms_A", "i1_err_pct", "phase_err_deg"]
        if self.no_window:
            return put(names, lambda: self.x(spec["current"]))
        i = self.x(spec["current"])
        put(["thd_h50_pct"], m.thd, i, dt, f1, H)
        put(["thd_full_pct"], m.thd_full, i, dt, f1)
        put(["i1_A"], lambda *a: abs(m.fundamental(*a)), i, dt, f1)
        put(["f1_measured_hz"], m.fundamental_frequency, i, dt, f1)
        if "reference" in spec or "reference_sine" in spec:
            r = held = self.x(spec["reference"]) if "reference" in spec else None
            if "reference_sine" in spec:
                amp, freq, phase = spec["reference_sine"]
                r = amp * np.sin(2 * np.pi * freq * self.t[self.w] + phase)
                if held is not None:
                    put(["es_held_rms_A"], m.rms_error, i, held)
            put(["es_rms_A"], m.rms_error, i, r)
            put(["i1_err_pct", "phase_err_deg"], m.magnitude_phase_error, i, r, dt, f1)
            if self.out.get("i1_A") == 0.0:  # no fundamental: a phase means nothing
                self.out["phase_err_deg"] = None
                self.errors["phase_err_deg"] = "the current has no fundamental component"

    def voltage(self):
        if "voltage" in self.spec:
            v = lambda: self.x(self.spec["voltage"])  # noqa: E731
            self.put(["thd_h50_v_pct"], lambda: m.thd(v(), self.dt, self.f1, self.H))
            self.put(["thd_full_v_pct"], lambda: m.thd_full(v(), self.dt, self.f1))

    def _fsw(self, name, refs, rate):
        # rate(rows of refs from the window's first row to the last, the time between)
        if self.no_window:
            return self.put([name], lambda: self.x(refs[0]))
        idx = [self.col[r] for r in refs]
        self.put([name], rate, self.data[self.w.start:, idx], float(self.t[-1] - self.t[self.w.start]))

    def switching(self):
        for key, name, rate in (("turn_on_counters", "fsw_device_hz", _counted),
                                ("commutation_counters", "commutations_device_hz", _counted),
                                ("gate_signals", "fsw_gates_hz", m.leg_switching_frequency)):
            if self.spec.get(key):
                self._fsw(name, self.spec[key], rate)

    def multilevel(self):
        spec, dt, f1, H = self.spec, self.dt, self.f1, self.H
        for key, (ref, base) in spec.get("fundamentals", {}).items():
            self.put([key], lambda r=ref, b=base: abs(m.fundamental(self.x(r), dt, f1)) / b)
        for key, (ref, order) in spec.get("harmonics", {}).items():
            self.put([key], lambda r=ref, h=order: abs(m.fundamental(self.x(r), dt, h * f1)))
        for key, ref in spec.get("rate_fundamentals", {}).items():
            self.put([key], lambda r=ref: abs(m.fundamental(self.rate(r), dt, f1)))
        for key, ref in spec.get("thd_of", {}).items():
            self.put([f"thd_{key}_h50_pct"], lambda r=ref: m.thd(self.x(r), dt, f1, H))
            self.put([f"thd_{key}_full_pct"], lambda r=ref: m.thd_full(self.x(r), dt, f1))
        if spec.get("switching_base_hz") and self.out.get("commutations_device_hz") is not None:
            self.out["commutations_device_pu"] = self.out["commutations_device_hz"] / spec["switching_base_hz"]

    def response(self):
        resp, t = self.spec.get("response"), self.t_all
        if not resp:
            return
        if "reference_sine" in resp:  # the new reference, continuous (a held one lags)
            amp, freq, phase = resp["reference_sine"]
            ref = amp * np.sin(2 * np.pi * freq * t + phase)
        elif isinstance(resp["reference"], str):
            ref = self.whole(resp["reference"])
        else:                         # a constant set-point (a DC-link voltage, a speed)
            ref = float(resp["reference"])
        err = np.abs(self.whole(resp["signal"]) - ref)
        n_avg = int(round(resp.get("average", 0.0) / self.dt))
        if n_avg > 1:  # a moving average over the switching ripple
            err = np.convolve(err, np.ones(n_avg) / n_avg, mode="same")
        if resp.get("rule", "last") == "first":
            # the first entry into the band after the step: with a switching ripple wider than
            # the band the error leaves it again and again, and no "last exit" exists
            after = np.flatnonzero((t >= resp["at"]) & (err <= resp["band"]))
            self.out["response_s"] = float(t[after[0]] - resp["at"]) if after.size else None
            if not after.size:
                self.errors["response_s"] = "the error never entered the band"
        else:
            self.put(["response_s"], lambda: m.settling_time(t, err, resp["at"], 0.0, resp["band"], band=1.0))

    def window_tables(self):
        spec, put, x = self.spec, self.put, self.x
        for key, ref in spec.get("means", {}).items():
            put([key], lambda r=ref: np.mean(x(r)))
        for key, ref in spec.get("rms", {}).items():  # RMS over the steady window
            put([key], lambda r=ref: np.sqrt(np.mean(x(r) ** 2)))
        for key, ref in spec.get("peak", {}).items():  # largest magnitude over the steady window
            put([key], lambda r=ref: np.max(np.abs(x(r))))

    def run_tables(self):
        spec, out = self.spec, self.out
        for key, ref in spec.get("peak_run", {}).items():  # largest magnitude over the whole run
            out[key] = float(np.max(np.abs(self.whole(ref))))
        for table, get in (("rmse", self.x), ("rmse_run", self.whole)):
            for key, (sig, ref, *factor) in spec.get(table, {}).items():  # against a value or a signal
                self.put([key], lambda g=get, s=sig, r=ref, k=(factor[0] if factor else 1.0):
                         m.rms_error(g(s), k * (g(r) if isinstance(r, str) else r)))
        for key, counters in spec.get("fsw", {}).items():  # turn-ons per device per second, a group
            self._fsw(key, counters, _counted)

    def step(self):
        step = self.spec.get("step")
        if step:
            args = (self.t_all, self.whole(step["signal"]), step["at"], step["final"], step["initial"])
            self.put(["settling_s"], lambda: m.settling_time(*args, band=step.get("band", 0.05)))
            self.put(["overshoot_step_pct", "overshoot_final_pct"], lambda: m.overshoot(*args))

    def mode(self):
        mode = self.spec.get("mode")
        if not mode:
            return
        mv, t = self.whole(mode["signal"]), self.t_all
        # a row holds the mode in effect from its time until the next row
        durations = np.diff(t, append=t[-1])
        for v in sorted({int(x) for x in mv}):
            self.out[f"time_mode{v}_s"] = float(durations[mv == v].sum())
        self.out["mode_changes"] = int(np.count_nonzero(np.diff(mv)))
        if self.no_window:
            self.out["mode_changes_window"] = None
            self.errors["mode_changes_window"] = self.no_window
        else:
            self.out["mode_changes_window"] = int(np.count_nonzero(np.diff(mv[self.w_all.start:])))