"""One FMU instance driven call by call through fmpy (Co-Simulation or Model Exchange), with
variables by name and the FMU's log collected: the helper the co-simulation master and the
tests share."""

from __future__ import annotations

import contextlib
import itertools
import sys
import threading
import types
import weakref
from ctypes import byref

import fmpy
import fmpy.fmi2
import fmpy.logging
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, FMU2Slave, fmi2CallbackFunctions

from .errors import FMUError

STATUS = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]


def _registry() -> types.ModuleType:
    """The process's one logger callback and the live Loggers it serves, kept in sys.modules so
    that copies of this code pickled by value (sweep workers) share them.

    fmpy's logger proxy (it formats the FMU's variadic message in C) keeps a single global
    pointer to the Python callback it forwards to, replaced at every registration. So this
    process registers one callback, which never dies, and routes each message by the
    componentEnvironment pointer to the Logger of its instance. A callback per Logger would leave
    that pointer dangling once the Logger is collected (a crash at the next FMU's log message),
    and would send the messages of concurrent instances to the last one."""
    registry = sys.modules.get("_qcar_fmu_loggers")
    if registry is None:
        registry = types.ModuleType("_qcar_fmu_loggers")
        registry.loggers = weakref.WeakValueDictionary()
        registry.ids = itertools.count(1)
        registry.lock = threading.Lock()

        def dispatch(env, name, status, category, message):
            logger = registry.loggers.get(env or 0)
            if logger is not None:
                logger._log(status, category, message)
            else:  # an instance of someone else's callbacks (fmpy's defaults): print as fmpy does
                label = STATUS[status] if 0 <= status < len(STATUS) else str(status)
                print(f"[{label.upper()}] {message.decode(errors='replace')}")

        registry.callback = fmpy.fmi2.fmi2CallbackLoggerTYPE(dispatch)
        sys.modules["_qcar_fmu_loggers"] = registry
    return registry


class Logger:
    """Collects (status, category, message) of the FMU's log calls; `callbacks` is the
    fmi2CallbackFunctions to instantiate with."""

    def __init__(self):
        self.messages: list[tuple[int, str, str]] = []
        registry = _registry()
        with registry.lock:
            self.id = next(registry.ids)
            registry.loggers[self.id] = self
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = registry.callback
        # fmpy's C functions by module attribute: they cannot be pickled by value, and this code
        # is (sweep workers get it from the client).
        self.callbacks.allocateMemory = fmpy.fmi2.fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        self.callbacks.freeMemory = fmpy.fmi2.fmi2CallbackFreeMemoryTYPE(fmpy.free)
        self.callbacks.componentEnvironment = self.id
        fmpy.logging.addLoggerProxy(byref(self.callbacks))  # formats the variadic "%s" message

    def _log(self, status, category, message):
        self.messages.append((status, category.decode(errors="replace"), message.decode(errors="replace")))

    def text(self) -> str:
        return "\n".join(m for _, _, m in self.messages)

    def problems(self) -> list[str]:
        """The lines of status Warning and worse: what a failed call said about itself."""
        return [m for status, _, m in self.messages if status >= 1]

    def clear(self):
        self.messages.clear()


@contextlib.contextmanager
def reported(*instances: Instance):
    """Turns a failed FMI call of any of `instances` into an FMUError that carries the FMU's
    own log lines (warning and worse) of those instances."""
    try:
        yield
    except FMICallException as e:
        raise FMUError(e, [line for i in instances for line in i.log.problems()]) from None


class Instance:
    """An instantiated FMU with name-based access and a log collector.

    kind "cs" (FMU2Slave) or "me" (FMU2Model); `md` is fmpy's model description and `unzipdir`
    the extracted FMU. `start()` sets parameters and initializes; for ME it also enters
    continuous-time mode."""

    def __init__(self, md, unzipdir, name="qcar", kind="cs", logging_on=False, info=None):
        self.md = md
        self.kind = kind
        self.info = info  # a ModelInfo: switch names accepted by set()
        self.vars = {v.name: v for v in md.modelVariables}
        self.log = Logger()
        if kind == "cs":
            self.fmu = FMU2Slave(
                guid=md.guid,
                unzipDirectory=unzipdir,
                modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName=name,
            )
        else:
            self.fmu = FMU2Model(
                guid=md.guid,
                unzipDirectory=unzipdir,
                modelIdentifier=md.modelExchange.modelIdentifier,
                instanceName=name,
            )
        self.fmu.instantiate(callbacks=self.log.callbacks, loggingOn=logging_on)
        self.time = 0.0
        self._freed = False

    # -- values by name -----------------------------------------------------------------------
    def vr(self, *names) -> list[int]:
        return [self.vars[n].valueReference for n in names]

    def set(self, **values):
        set_values(self.fmu, self.vars, info=self.info, **values)

    def get(self, name):
        v = self.vars[name]
        if v.type == "Real":
            return self.fmu.getReal([v.valueReference])[0]
        if v.type == "Boolean":
            return self.fmu.getBoolean([v.valueReference])[0]
        return self.fmu.getInteger([v.valueReference])[0]

    def get_reals(self, *names) -> list[float]:
        return self.fmu.getReal(self.vr(*names))

    # -- life cycle ---------------------------------------------------------------------------
    def start(self, start_time=0.0, stop_time=None, **params):
        self.set(**params)
        self.fmu.setupExperiment(startTime=start_time, stopTime=stop_time)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        if self.kind == "me":
            self.fmu.newDiscreteStates()
            self.fmu.enterContinuousTimeMode()
        self.time = start_time
        return self

    def step(self, h):
        self.fmu.doStep(currentCommunicationPoint=self.time, communicationStepSize=h)
        self.time += h

    def run(self, duration, h):
        for _ in range(int(round(duration / h))):
            self.step(h)

    def feed_road(self, q, dq, ddq, dddq=0.0):
        """External road at the current communication point, with derivatives for the step."""
        self.fmu.setReal(self.vr("q_in", "dq_in"), [q, dq])
        self.fmu.setRealInputDerivatives(self.vr("q_in", "dq_in", "q_in"), [1, 1, 2], [dq, ddq, ddq])
        if dddq:
            self.fmu.setRealInputDerivatives(self.vr("dq_in"), [2], [dddq])

    def free(self):
        """Terminates (where the state allows) and frees the instance; safe to call twice."""
        if self._freed:
            return
        self._freed = True
        try:
            self.fmu.terminate()
        except FMICallException:
            pass
        self.fmu.freeInstance()

    close = free


def set_values(fmu, variables: dict, info=None, **values) -> None:
    """Sets variables of an instantiated fmpy FMU2Slave/FMU2Model by name. Switches may be given
    by item name ("B", "External"); with `info` (a ModelInfo) names come from the model
    description, else from the Enumeration type of the variable."""
    for name, value in values.items():
        v = variables[name]
        if isinstance(value, str):
            if info is not None:
                value = info.coerce(name, value)
            elif v.declaredType is not None and v.declaredType.items:
                value = {i.name: int(i.value) for i in v.declaredType.items}[value]
        if v.type == "Real":
            fmu.setReal([v.valueReference], [float(value)])
        elif v.type == "Boolean":
            fmu.setBoolean([v.valueReference], [bool(value)])
        else:
            fmu.setInteger([v.valueReference], [int(value)])
