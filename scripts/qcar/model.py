"""What the FMU's model description says about its variables, and the checks of user input
against it: names (with the closest names suggested), types, switch items and ranges.

Switch items (roadClass A-H, roadSource Internal/External, ...) are read from the vendor
annotation `<Tool name="qcar"><Switches>` of the shipped modelDescription.xml and, for FMUs whose
switches are still Enumeration variables, from their Enumeration type definitions."""

from __future__ import annotations

import difflib
import math
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import read_model_description

from .errors import ParameterError, QcarError

SETTABLE_CAUSALITIES = ("parameter", "input")


@dataclass
class Variable:
    name: str
    type: str  # Real, Integer, Boolean, String, Enumeration
    causality: str
    variability: str
    value_reference: int
    unit: str = ""
    min: float | None = None
    max: float | None = None
    start: object = None
    description: str = ""
    #: switch items: name -> integer value (empty for other variables)
    items: dict[str, int] = field(default_factory=dict)
    item_descriptions: dict[str, str] = field(default_factory=dict)

    @property
    def settable(self) -> bool:
        return self.causality in SETTABLE_CAUSALITIES

    @property
    def is_switch(self) -> bool:
        return bool(self.items)

    def item_name(self, value) -> str:
        """The item name of a switch value (the value itself if it names no item)."""
        for name, v in self.items.items():
            if v == int(value):
                return name
        return str(value)

    def allowed(self) -> str:
        """What values the variable takes, as a user reads it."""
        if self.items:
            return ", ".join(f"{n} ({v})" for n, v in self.items.items())
        if self.type == "Boolean":
            return "true or false"
        as_text = (lambda x: str(int(x))) if self.type == "Integer" else _num
        lo = "-inf" if self.min is None else as_text(self.min)
        hi = "+inf" if self.max is None else as_text(self.max)
        kind = "an integer" if self.type == "Integer" else "a number"
        unit = f" {self.unit}" if self.unit not in ("", "1") else ""
        return f"{kind} in [{lo}, {hi}]{unit}"


def _num(x) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


def _float(text):
    return None if text in (None, "") else float(text)


def _start(kind: str, text):
    if text is None:
        return None
    if kind == "Real":
        return float(text)
    if kind in ("Integer", "Enumeration"):
        return int(text)
    if kind == "Boolean":
        return text in ("true", "1")
    return text


def read_switches(xml_text: bytes) -> dict[str, dict[str, tuple[int, str]]]:
    """Switch items of the vendor annotation: variable -> item name -> (value, description)."""
    root = ET.fromstring(xml_text)
    switches: dict[str, dict[str, tuple[int, str]]] = {}
    for tool in root.iterfind("VendorAnnotations/Tool"):
        if tool.get("name") != "qcar":
            continue
        for switch in tool.iterfind("Switches/Switch"):
            items = {i.get("name"): (int(i.get("value")), i.get("description", "")) for i in switch.iterfind("Item")}
            switches[switch.get("variable")] = items
    return switches


class ModelInfo:
    """The variables of one FMU, read from its model description."""

    def __init__(self, fmu: str | Path):
        self.path = Path(fmu)
        if not self.path.exists():
            raise QcarError(f"FMU not found: {self.path} (build it with scripts/build_fmu.sh, or pass --fmu PATH)")
        if self.path.is_dir():
            raise QcarError(f"{self.path} is a directory, not an .fmu file (pass --fmu PATH.fmu)")
        try:
            with zipfile.ZipFile(self.path) as z:
                xml_text = z.read("modelDescription.xml")
        except zipfile.BadZipFile:
            raise QcarError(
                f"{self.path} is not an FMU: not a zip archive (rebuild it with scripts/build_fmu.sh)"
            ) from None
        except KeyError:
            raise QcarError(f"{self.path} is not an FMU: it has no modelDescription.xml") from None
        try:
            self.model_description = read_model_description(str(self.path))
        except Exception as e:  # fmpy's schema validation or XML errors
            raise QcarError(f"{self.path}: its modelDescription.xml is invalid: {e}") from None
        md = self.model_description
        switches = read_switches(xml_text)
        self.variables: dict[str, Variable] = {}
        for v in md.modelVariables:
            declared = v.declaredType
            unit = v.unit or (declared.unit if declared is not None and getattr(declared, "unit", None) else "")
            var = Variable(
                name=v.name,
                type=v.type,
                causality=v.causality,
                variability=v.variability,
                value_reference=v.valueReference,
                unit=unit or "",
                min=_float(v.min if v.min is not None else getattr(declared, "min", None)),
                max=_float(v.max if v.max is not None else getattr(declared, "max", None)),
                start=_start(v.type, v.start),
                description=v.description or "",
            )
            if v.name in switches:
                var.items = {n: value for n, (value, _) in switches[v.name].items()}
                var.item_descriptions = {n: d for n, (_, d) in switches[v.name].items()}
            elif v.type == "Enumeration" and declared is not None:
                var.items = {i.name: int(i.value) for i in declared.items}
                var.item_descriptions = {i.name: i.description or "" for i in declared.items}
            if var.items and var.min is None:
                var.min, var.max = min(var.items.values()), max(var.items.values())
            self.variables[v.name] = var
        experiment = md.defaultExperiment
        self.default_stop_time = float(experiment.stopTime) if experiment and experiment.stopTime else 10.0

    # -- names --------------------------------------------------------------------------------
    def __getitem__(self, name: str) -> Variable:
        return self.variable(name)

    def variable(self, name: str, what: str = "variable") -> Variable:
        var = self.variables.get(name)
        if var is None:
            raise ParameterError(self.unknown(name, what))
        return var

    def unknown(self, name: str, what: str = "variable", candidates=None) -> str:
        names = list(candidates if candidates is not None else self.variables)
        close = difflib.get_close_matches(name, names, n=3, cutoff=0.6)
        lowered = [n for n in names if n.lower() == name.lower() and n not in close]
        close = lowered + close
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        return f"{name} is not a {what} of the FMU{hint} ('qcar info' lists them)"

    def settable_names(self) -> list[str]:
        return [n for n, v in self.variables.items() if v.settable]

    def output_names(self) -> list[str]:
        return [n for n, v in self.variables.items() if v.causality == "output"]

    def switch(self, name: str) -> dict[str, int]:
        return self.variables[name].items

    # -- values -------------------------------------------------------------------------------
    def coerce(self, name: str, value):
        """The value of parameter/input `name` in its own type, after checking it against the
        model description: a switch item name or integer, a number in range, a Boolean. Raises
        ParameterError saying what is allowed."""
        var = self.variables.get(name)
        if var is None:
            raise ParameterError(self.unknown(name, "parameter", self.settable_names()))
        if not var.settable:
            kind = {
                "output": "an output",
                "calculatedParameter": "a calculated parameter",
                "local": "a local variable",
                "independent": "the independent variable",
            }.get(var.causality, f"a {var.causality} variable")
            raise ParameterError(
                f"{name} is {kind} and cannot be set; settable are the parameters and inputs ('qcar info')"
            )
        text = value.strip() if isinstance(value, str) else value
        if var.items:
            if isinstance(text, str):
                for item, v in var.items.items():
                    if item == text or item.lower() == text.lower():
                        return v
                try:
                    number = int(text)
                except ValueError:
                    raise ParameterError(
                        f"{name} = {text} is not one of its values; allowed: {var.allowed()}"
                    ) from None
            elif isinstance(text, bool):
                raise ParameterError(f"{name} = {text} is not one of its values; allowed: {var.allowed()}")
            else:
                number = text
            if isinstance(number, float) and not number.is_integer():
                raise ParameterError(f"{name} = {number:g} is not one of its values; allowed: {var.allowed()}")
            if int(number) not in var.items.values():
                raise ParameterError(f"{name} = {int(number)} is not one of its values; allowed: {var.allowed()}")
            return int(number)
        if var.type == "Boolean":
            if isinstance(text, bool):
                return text
            if isinstance(text, (int, float)) and text in (0, 1):
                return bool(text)
            flag = {
                "true": True,
                "false": False,
                "1": True,
                "0": False,
                "yes": True,
                "no": False,
                "on": True,
                "off": False,
            }
            if isinstance(text, str) and text.lower() in flag:
                return flag[text.lower()]
            raise ParameterError(f"{name} = {text} is not a Boolean; allowed: true or false")
        if var.type == "String":
            return str(text)
        try:
            number = float(text)
        except (TypeError, ValueError):
            raise ParameterError(f"{name} = {text} is not a number; allowed: {var.allowed()}") from None
        if isinstance(text, bool):
            raise ParameterError(f"{name} = {text} is not a number; allowed: {var.allowed()}")
        if not math.isfinite(number):
            raise ParameterError(f"{name} = {text} is not finite; allowed: {var.allowed()}")
        if var.type == "Integer":
            if not number.is_integer():
                raise ParameterError(f"{name} = {text} is not an integer; allowed: {var.allowed()}")
            number = int(number)
        unit = f" {var.unit}" if var.unit not in ("", "1") else ""
        if var.min is not None and number < var.min:
            raise ParameterError(
                f"{name} = {_num(number)}{unit} is below its minimum {_num(var.min)}; allowed: {var.allowed()}"
            )
        if var.max is not None and number > var.max:
            raise ParameterError(
                f"{name} = {_num(number)}{unit} is above its maximum {_num(var.max)}; allowed: {var.allowed()}"
            )
        return number

    def coerce_all(self, values: dict) -> dict:
        return {name: self.coerce(name, value) for name, value in values.items()}

    def display(self, name: str, value):
        """A value as a table shows it: switch items by name, others unchanged."""
        var = self.variables[name]
        return var.item_name(value) if var.items else value
