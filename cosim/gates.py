"""CI gates: assertions on a study's group statistics, a Markdown summary and JUnit XML.

```yaml
gates:
  - name: the paper's MPC row
    where: {scenario: nominal, variant: mpc}
    check: mean(rmse_ey) <= 0.02831
  - name: combined scheduler no worse than fixed
    where: {scenario: nominal}
    check: upper95(paired(rmse_ey, hybrid/all - hybrid/fixed)) <= 0.001
```

A check is `STAT OP NUMBER` with OP one of <=, <, >=, >, == and STAT one of
`mean(m)`, `max(m)`, `min(m)`, `rate(flag)`, `paired(m, A - B)`, or `lower95(...)` /
`upper95(...)` around mean, rate or paired (the bound of its 95 % interval); A and B
are two variants, or two scenarios (`paired(rmse_ey, spoofed - icy_curve)`). It is
parsed by one regular expression, never evaluated as code. A gate fails when its
comparison is false, when no episode matches `where`, or when the matched episodes hold
an errored episode (an error is never a success; `rate(error)` and `rate(failed)`
gates count them instead).
"""

from __future__ import annotations

import math
import operator
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

import yaml
from pydantic import Field, ValidationError, field_validator

from controllers.params import Params
from cosim import study_report as sr
from cosim.errors import CosimError
from cosim.scenario import describe_error

METRICS = (*sr.MEANS, "final_ey")
OPS = {"<=": operator.le, "<": operator.lt, ">=": operator.ge, ">": operator.gt, "==": operator.eq}
_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_CHECK = re.compile(
    r"^\s*(?:(?P<bound>lower95|upper95)\s*\(\s*)?(?P<func>mean|max|min|rate|paired)\s*\(\s*(?P<arg>[A-Za-z_]\w*)"
    r"\s*(?:,\s*(?P<a>[^\s,()]+)\s+-\s+(?P<b>[^\s,()]+)\s*)?\)\s*(?(bound)\))\s*(?P<op><=|>=|==|<|>)\s*"
    rf"(?P<num>{_NUM})\s*$")


@dataclass(frozen=True)
class Check:
    bound: str | None
    func: str
    arg: str
    a: str | None
    b: str | None
    op: str
    threshold: float


def parse_check(text: str) -> Check:
    """Parse `upper95(paired(rmse_ey, A - B)) <= 0.001` and friends; ValueError says what is wrong."""
    m = _CHECK.match(text)
    if m is None:
        raise ValueError(f"expected e.g. 'mean(rmse_ey) <= 0.02' or 'upper95(paired(rmse_ey, A - B)) <= 0', "
                         f"got {text!r}")
    c = Check(m["bound"], m["func"], m["arg"], m["a"], m["b"], m["op"], float(m["num"]))
    if c.func == "paired" and c.a is None:
        raise ValueError(f"paired(metric, A - B) needs two variants, got {text!r}")
    if c.func != "paired" and c.a is not None:
        raise ValueError(f"{c.func}() takes one name, got {text!r}")
    if c.func == "rate" and c.arg not in sr.RATES:
        raise ValueError(f"rate(): expected one of {list(sr.RATES)}, got {c.arg!r}")
    if c.func != "rate" and c.arg not in METRICS:
        raise ValueError(f"{c.func}(): expected a metric from {list(METRICS)}, got {c.arg!r}")
    if c.bound and c.func in ("max", "min"):
        raise ValueError(f"{c.bound}() applies to mean, rate or paired, not {c.func}()")
    return c


class Gate(Params):
    name: str = Field(min_length=1)
    check: str
    where: dict[str, Any] = {}

    @field_validator("check")
    @classmethod
    def _parses(cls, text: str) -> str:
        parse_check(text)
        return text


class GatesFile(Params):
    gates: list[Gate] = Field(min_length=1)


def load_gates(path: str | Path) -> list[Gate]:
    path = Path(path)
    if not path.is_file():
        raise CosimError(f"{path}: gates file not found")
    try:
        data = yaml.safe_load(path.read_text())
        return list(GatesFile.model_validate(data).gates)
    except yaml.YAMLError as exc:
        raise CosimError(f"{path}: malformed YAML: {str(exc).splitlines()[0]}") from None
    except ValidationError as exc:
        raise CosimError(f"{path}: {describe_error(exc)}") from None


def evaluate(gates: list[Gate], frame: sr.Frame) -> list[dict[str, Any]]:
    """Each gate's outcome: passed, value, its interval, the number compared, the threshold, and why."""
    variants, scenarios = set(frame.values("variant")), set(frame.values("scenario"))
    results = []
    for gate in gates:
        for key in gate.where:
            if key not in frame.cols:
                raise CosimError(f"gate {gate.name!r}: where.{key}: no such column in the results")
        c = parse_check(gate.check)
        if c.a is not None and not ({c.a, c.b} <= variants or {c.a, c.b} <= scenarios):
            raise CosimError(f"gate {gate.name!r}: {c.a} - {c.b}: expected two variants {sorted(variants)} "
                             f"or two scenarios {sorted(scenarios)}")
        sub = frame.where(**gate.where)
        if c.func == "paired":
            est = sr.paired(sub, c.arg, c.a, c.b)
        elif c.func == "rate":
            est = sr.rate(sub, c.arg)
        elif c.func == "mean":
            est = sr.mean(sub, c.arg)
        else:
            est = sr.extreme(sub, c.arg, c.func)
        compared = est.low if c.bound == "lower95" else est.high if c.bound == "upper95" else est.value
        errors = int((~sub.ok).sum())
        reason = ""
        if sub.n == 0:
            reason = "no episode matches `where`"
        elif errors and not (c.func == "rate" and c.arg in ("error", "failed")):
            reason = f"{errors} errored episode(s) in the group"
        elif not math.isfinite(compared):
            reason = "no value (no episode that ran and converged)"
        passed = not reason and OPS[c.op](compared, c.threshold)
        results.append({"name": gate.name, "check": gate.check, "where": gate.where, "passed": bool(passed),
                        "compared": compared, "threshold": c.threshold, "reason": reason, **est.as_dict()})
    return results


def _num(v: float | None) -> str:
    return "n/a" if v is None or not math.isfinite(v) else f"{v:.6g}"


def markdown(results: list[dict[str, Any]]) -> str:
    lines = ["| gate | check | result | value | 95 % interval | n | threshold |", "|---|---|---|---|---|---|---|"]
    for r in results:
        verdict = "pass" if r["passed"] else "**FAIL**" + (f" ({r['reason']})" if r["reason"] else "")
        lines.append(f"| {r['name']} | `{r['check']}` | {verdict} | {_num(r['value'])} | "
                     f"[{_num(r['low'])}, {_num(r['high'])}] | {r['n']} | {_num(r['threshold'])} |")
    failed = sum(not r["passed"] for r in results)
    lines += ["", f"{len(results) - failed} of {len(results)} gates pass."]
    return "\n".join(lines) + "\n"


def junit(results: list[dict[str, Any]], suite: str) -> bytes:
    """JUnit XML: one test case per gate, a <failure> for each failed one."""
    failed = sum(not r["passed"] for r in results)
    root = ET.Element("testsuites", tests=str(len(results)), failures=str(failed))
    ts = ET.SubElement(root, "testsuite", name=f"cosim gates: {suite}", tests=str(len(results)),
                       failures=str(failed), errors="0")
    for r in results:
        case = ET.SubElement(ts, "testcase", classname=f"cosim.gates.{suite}", name=r["name"])
        text = (f"{r['check']}: value {_num(r['value'])}, 95 % [{_num(r['low'])}, {_num(r['high'])}], "
                f"compared {_num(r['compared'])} against {_num(r['threshold'])}, n = {r['n']}")
        if r["passed"]:
            ET.SubElement(case, "system-out").text = text
        else:
            ET.SubElement(case, "failure", message=r["reason"] or "threshold not met").text = text
    ET.indent(root)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"
