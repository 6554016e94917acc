"""The master's exceptions: every message names the file/key, instance, variable or time."""


class CosimError(Exception):
    """Base of the master's errors."""

    exit_status = 1


class ConfigError(CosimError):
    """The experiment config is wrong; raised before any FMU is loaded (exit status 2)."""

    exit_status = 2

    def __init__(self, message: str, file: str | None = None, key: str | None = None):
        self.file, self.key, self.message = file, key, message
        where = ": ".join(x for x in (file, key) if x)
        super().__init__(f"{where}: {message}" if where else message)


class FmuError(CosimError):
    """An FMU returned fmi2Error/fmi2Fatal (or fmi2Discard from fmi2DoStep)."""

    def __init__(self, instance: str, function: str, time: float, status: int, log: list[str]):
        self.instance, self.function, self.time, self.status, self.log = instance, function, time, status, log
        label = {2: "discard", 3: "error", 4: "fatal"}.get(status, str(status))
        text = f"instance {instance!r}: {function} returned {label} at t = {time:.9g} s"
        # the first line also says why, when the FMU logged an error: the cause, usually
        cause = next((m.split("] ", 1)[1].splitlines()[0] for m in log
                      if m.startswith(("[error]", "[fatal]")) and "] " in m), None)
        if cause:
            text += f": {cause}"
        if log:
            text += "\n  FMU log:\n" + "\n".join("    " + line for m in log for line in m.splitlines())
        super().__init__(text)


class Terminated(CosimError):
    """An FMU asked to end the simulation (FMI 2 fmi2Discard with fmi2Terminated true,
    FMI 3 terminateSimulation): the run ends there, as ``terminated``, not as an error."""

    def __init__(self, instance: str, time: float, reached: float):
        self.instance, self.time, self.reached = instance, time, reached
        at = "" if reached != reached else f", having reached t = {reached:.9g} s"
        super().__init__(f"instance {instance!r} asked to end the simulation in its step from "
                         f"t = {time:.9g} s{at}")


class RunEnded(CosimError):
    """A run that did not finish: ``crashed`` (the process running the FMUs died) or
    ``timeout``; run.json says where it was."""

    def __init__(self, status: str, message: str):
        self.status = status
        super().__init__(message)


class NonFinite(CosimError):
    """A value read from an FMU, or produced by a connection, is NaN or infinite: the run
    stops (``failed``), naming the instance, the variable and the time."""

    def __init__(self, instance: str, variable: str, time: float, value: float, what: str):
        self.instance, self.variable, self.time, self.value, self.what = instance, variable, time, value, what
        super().__init__(f"{instance}.{variable} ({what}) is {value!r} at t = {time:.9g} s; a config "
                         f"allows it with allow_nonfinite = [\"{instance}.{variable}\"]")


class EnvironmentFault(CosimError):
    """The machine refused what the run needed (a full disk, a read-only or forbidden
    folder): not the config's fault, exit status 1, one line."""


def os_error_text(e: OSError) -> str:
    """An OSError in one line: what the machine said, and the file it concerns."""
    text = e.strerror or str(e)
    return f"{text}: {e.filename}" if e.filename else text
