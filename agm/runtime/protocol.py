"""The wire protocol of the AGM loop: key expressions and msgpack payloads.

This module is the protocol's one definition (docs/protocol.md says it in
words).  It imports no transport: it builds key expressions for a robot and
turns messages into bytes and back, validating every field so that a bad
payload is rejected with the name of the field that is wrong
(``proposal.model.symbols[2].type: missing 'type'``).

Every payload is a msgpack map; every put and reply carries the encoding
``application/msgpack`` (:data:`ENCODING`).
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass, field
from typing import Any, TypeVar, overload

import msgpack

from ..model import ModelError, WorldModel
from ..plans import PlanResult, Status, Step

ENCODING = "application/msgpack"
PROTOCOL_VERSION = 1

# Reply codes of a proposal.
ACCEPTED, STALE, INVALID, MALFORMED = "accepted", "stale", "invalid", "malformed"
TIMEOUT = "timeout"   # verification ran out of time: neither accepted nor proven invalid
UNAVAILABLE = "unavailable"   # the executive cannot make the change durable (a full disk): retry later
PROPOSAL_CODES = (ACCEPTED, STALE, INVALID, MALFORMED, TIMEOUT, UNAVAILABLE)
ROLES = ("router", "executive", "planner", "agent", "tool", "sim", "perception", "webview")

_NAME = re.compile(r"^[A-Za-z0-9_.\-]+$")
_T = TypeVar("_T")


class ProtocolError(ValueError):
    """A payload does not follow the protocol; the message names the field."""

    def __init__(self, field_name: str, problem: str):
        super().__init__(f"{field_name}: {problem}")
        self.field = field_name
        self.problem = problem


def check_name(value: str, what: str) -> str:
    """Robot, role and component names: one key chunk, no wildcards."""
    if not isinstance(value, str) or not _NAME.match(value):
        raise ProtocolError(what, f"{value!r} is not a valid name (letters, digits, '_', '-', '.')")
    return value


# -- key expressions -----------------------------------------------------------

class Keys:
    """The key expressions of one robot: everything lives under ``agm/<robot>/``,
    so two robots' traffic never mixes."""

    def __init__(self, robot: str):
        self.robot = check_name(robot, "robot")
        self.prefix = f"agm/{robot}"
        p = self.prefix
        self.model = f"{p}/model"
        self.model_attributes = f"{p}/model/attributes"
        self.plan = f"{p}/plan"
        # An agent proposes and sends attribute updates on keys that end in its own name,
        # so the secure profile's ACL can bind the name to the agent's login, and the
        # executive takes the name from the key, never from the payload.
        self.proposal_all = f"{p}/proposal/*"
        self.attributes_all = f"{p}/attributes/*"
        self.mission = f"{p}/mission"
        self.events = f"{p}/events"
        self.planner_plan = f"{p}/planner/plan"
        self.planner_verify = f"{p}/planner/verify"
        self.alive_all = f"{p}/alive/**"
        self.agent_info_all = f"{p}/agent/*"
        # The robot's body (a simulator or a real base) and its perception.
        self.sim_cloud = f"{p}/sim/cloud"
        self.sim_command = f"{p}/sim/command"
        self.sim_truth = f"{p}/sim/truth"
        self.perception_scan = f"{p}/perception/scan"
        self.perception_primitives = f"{p}/perception/primitives"

    def alive(self, role: str, name: str) -> str:
        if role not in ROLES:
            raise ProtocolError("role", f"{role!r} is not one of {', '.join(ROLES)}")
        return f"{self.prefix}/alive/{role}/{check_name(name, 'name')}"

    def alive_role(self, role: str) -> str:
        """The liveliness selector of every component of one role."""
        if role not in ROLES:
            raise ProtocolError("role", f"{role!r} is not one of {', '.join(ROLES)}")
        return f"{self.prefix}/alive/{role}/*"

    def agent_info(self, name: str) -> str:
        return f"{self.prefix}/agent/{check_name(name, 'name')}"

    def proposal(self, agent: str) -> str:
        return f"{self.prefix}/proposal/{check_name(agent, 'agent')}"

    def attributes(self, agent: str) -> str:
        return f"{self.prefix}/attributes/{check_name(agent, 'agent')}"

    def sender(self, key: str, kind: str) -> str:
        """The agent a ``proposal/<agent>`` or ``attributes/<agent>`` key names
        (``kind``: "proposal" or "attributes"); ProtocolError when it names none."""
        head = f"{self.prefix}/{kind}/"
        name = key[len(head):] if key.startswith(head) else ""
        if "/" in name or not _NAME.match(name):
            raise ProtocolError(f"{kind} key", f"{key!r} does not end in one agent's name ({head}<agent>)")
        return name

    def parse_alive(self, key: str) -> tuple[str, str] | None:
        """(role, name) of a liveliness key of this robot, else None."""
        head = self.prefix + "/alive/"
        if not key.startswith(head):
            return None
        parts = key[len(head):].split("/")
        return (parts[0], parts[1]) if len(parts) == 2 else None


# -- bytes <-> plain data -------------------------------------------------------

def pack(obj: object) -> bytes:
    packed: bytes = msgpack.packb(obj, use_bin_type=True)  # msgpack ships no stubs: Any
    return packed


def unpack(payload: bytes | None, what: str) -> dict[Any, Any]:
    """Bytes to a msgpack map; anything else is a ProtocolError naming ``what``.
    (Plain data: any values, and keys need not be strings, strict_map_key=False.)"""
    if payload is None or len(payload) == 0:
        raise ProtocolError(what, "empty payload")
    try:
        data = msgpack.unpackb(payload, raw=False, strict_map_key=False)  # msgpack ships no stubs: Any
    except Exception as e:  # noqa: BLE001 - msgpack raises several unrelated types
        raise ProtocolError(what, f"not valid msgpack ({e.__class__.__name__}: {e})") from None
    if not isinstance(data, dict):
        raise ProtocolError(what, f"expected a map, got {type(data).__name__}")
    return data


def peek_int(payload: bytes | None, name: str) -> int | None:
    """The top-level integer ``name`` of a msgpack map, read without decoding the rest
    (a model's ``version``, a proposal's ``base_version``: a stale proposal is answered
    without decoding its model); None when the payload holds no such integer (the full
    decode then says what is wrong)."""
    if not payload:
        return None
    u = msgpack.Unpacker(raw=False, strict_map_key=False)
    try:
        u.feed(payload)
        for _ in range(u.read_map_header()):
            if u.unpack() == name:
                v = u.unpack()
                return v if isinstance(v, int) and not isinstance(v, bool) else None
            u.skip()
    except Exception:  # noqa: BLE001 - msgpack raises several unrelated types
        return None
    return None


_Kind = type[_T] | tuple[type[_T], ...]


@overload
def _get(d: dict[Any, Any], what: str, name: str, kind: _Kind[_T]) -> _T: ...
@overload
def _get(d: dict[Any, Any], what: str, name: str, kind: _Kind[_T], required: bool, default: _T) -> _T: ...
@overload
def _get(d: dict[Any, Any], what: str, name: str, kind: _Kind[_T], required: bool = ...,
         default: None = None) -> _T | None: ...
def _get(d: dict[Any, Any], what: str, name: str, kind: _Kind[_T], required: bool = True,
         default: _T | None = None) -> _T | None:
    """``d[name]`` checked to be a ``kind`` (a type or a tuple of types; a bool is
    never an int unless ``kind`` says bool); missing or None: ``default``, or a
    ProtocolError when ``required``."""
    if name not in d or d[name] is None:
        if required:
            raise ProtocolError(f"{what}.{name}", "missing")
        return default
    v = d[name]
    kinds: tuple[type[_T], ...] = kind if isinstance(kind, tuple) else (kind,)
    if isinstance(v, bool) and bool not in kinds:
        raise ProtocolError(f"{what}.{name}", f"expected {_kname(kinds)}, got {v!r}")
    if not isinstance(v, kinds):
        raise ProtocolError(f"{what}.{name}", f"expected {_kname(kinds)}, got {type(v).__name__} {v!r:.60}")
    return v


def _kname(kinds: tuple[type[object], ...]) -> str:
    return " or ".join(k.__name__ for k in kinds)


def _model(d: dict[str, Any], what: str) -> WorldModel:
    try:
        return WorldModel.from_dict(d, where=what)
    except ModelError as e:
        msg = str(e)
        head, _, rest = msg.partition(": ")
        raise ProtocolError(head if rest else what, rest or msg) from None


def _str_map(v: object, what: str) -> dict[str, str]:
    if v is None:
        return {}
    if not isinstance(v, dict):
        raise ProtocolError(what, f"expected a map, got {type(v).__name__}")
    for k, x in v.items():
        if not isinstance(k, str):
            raise ProtocolError(what, f"key {k!r} is not a string")
        if not isinstance(x, str):
            raise ProtocolError(f"{what}.{k}", f"expected str, got {type(x).__name__}")
    return dict(v)


# -- model ----------------------------------------------------------------------

def encode_model(model: WorldModel) -> bytes:
    return pack(model.to_dict())


def decode_model(payload: bytes, what: str = "model") -> WorldModel:
    return _model(unpack(payload, what), what)


# -- plan -----------------------------------------------------------------------

@dataclass
class PlanMsg(PlanResult):
    """A plan on the wire: the planner's outcome for one model version, plus what the
    executive adds before broadcasting it.  Steps are agm.plans.Step (a hierarchical
    step is abstract, decomposed when it comes first)."""

    model_version: int = field(default=-1, kw_only=True)
    mission_achieved: bool = field(default=False, kw_only=True)
    missing_agents: list[str] = field(default_factory=list, kw_only=True)  # plan rules no live agent implements
    planner: str = field(default="", kw_only=True)  # who planned it: a planner service's name, or "in-process"

    @classmethod
    def of(cls, result: PlanResult, model_version: int, planner: str, **kw: Any) -> PlanMsg:
        return cls(result.status, list(result.steps) if result.solved else [], result.cost if result.solved else 0.0,
                   result.seconds, result.expanded, result.generated, result.message,
                   model_version=model_version, planner=planner, **kw)

    def to_dict(self) -> dict[str, Any]:
        return {"model_version": self.model_version, "status": self.status.value,
                "steps": [_step_dict(s) for s in self.steps], "cost": float(self.cost),
                "mission_achieved": self.mission_achieved, "missing_agents": list(self.missing_agents),
                "message": self.message, "planner": self.planner, "seconds": float(self.seconds)}


def _step_dict(s: Step) -> dict[str, Any]:
    d: dict[str, Any] = {"rule": s.rule, "params": dict(s.params)}
    if s.hierarchical:
        d["hierarchical"] = True
    return d


def plan_from_dict(d: dict[Any, Any], what: str = "plan") -> PlanMsg:
    steps: list[Step] = []
    for i, s in enumerate(_get(d, what, "steps", list)):
        at = f"{what}.steps[{i}]"
        if not isinstance(s, dict):
            raise ProtocolError(at, f"expected a map, got {type(s).__name__}")
        rule = _get(s, at, "rule", str)
        params = _get(s, at, "params", dict)
        for k, v in params.items():
            if not isinstance(k, str) or not isinstance(v, int) or isinstance(v, bool):
                raise ProtocolError(f"{at}.params", f"expected variable -> integer id, got {k!r}: {v!r}")
        steps.append(Step(rule, dict(params), _get(s, at, "hierarchical", bool, False, False)))
    missing = _get(d, what, "missing_agents", list, required=False, default=[])
    if not all(isinstance(x, str) for x in missing):
        raise ProtocolError(f"{what}.missing_agents", "expected a list of rule names")
    status = _get(d, what, "status", str)
    try:
        known = Status(status)
    except ValueError:
        raise ProtocolError(f"{what}.status", f"unknown status {status!r:.40}") from None
    return PlanMsg(known, model_version=_get(d, what, "model_version", int),
                   steps=steps, cost=float(_get(d, what, "cost", (int, float), False, 0.0)),
                   mission_achieved=_get(d, what, "mission_achieved", bool, False, False),
                   missing_agents=list(missing), message=_get(d, what, "message", str, False, ""),
                   planner=_get(d, what, "planner", str, False, ""),
                   seconds=float(_get(d, what, "seconds", (int, float), False, 0.0)))


def encode_plan(p: PlanMsg) -> bytes:
    return pack(p.to_dict())


def decode_plan(payload: bytes, what: str = "plan") -> PlanMsg:
    return plan_from_dict(unpack(payload, what), what)


# -- proposal -------------------------------------------------------------------

@dataclass
class Proposal:
    agent: str
    base_version: int
    model: WorldModel

    def to_dict(self) -> dict[str, Any]:
        return {"agent": self.agent, "base_version": self.base_version, "model": self.model.to_dict()}


def encode_proposal(p: Proposal) -> bytes:
    return pack(p.to_dict())


def decode_proposal(payload: bytes, what: str = "proposal", agent: str | None = None) -> Proposal:
    """``agent``: the name the key gave (the executive's view); the payload's own
    ``agent``, optional then, must agree with it."""
    d = unpack(payload, what)
    agent = _sender(d, what, agent)
    base = _get(d, what, "base_version", int)
    model = _model(_get(d, what, "model", dict), f"{what}.model")
    return Proposal(agent, base, model)


@dataclass
class ProposalReply:
    accepted: bool
    version: int        # the executive's model version after handling the proposal
    reason: str
    code: str           # accepted | stale | invalid | malformed

    def to_dict(self) -> dict[str, Any]:
        return {"accepted": self.accepted, "version": self.version, "reason": self.reason, "code": self.code}


def encode_proposal_reply(r: ProposalReply) -> bytes:
    return pack(r.to_dict())


def decode_proposal_reply(payload: bytes, what: str = "proposal_reply") -> ProposalReply:
    d = unpack(payload, what)
    code = _get(d, what, "code", str)
    if code not in PROPOSAL_CODES:
        raise ProtocolError(f"{what}.code", f"{code!r} is not one of {', '.join(PROPOSAL_CODES)}")
    return ProposalReply(_get(d, what, "accepted", bool), _get(d, what, "version", int),
                         _get(d, what, "reason", str, False, ""), code)


# -- attribute updates ------------------------------------------------------------

@dataclass
class AttributeUpdate:
    agent: str
    symbols: dict[int, dict[str, str]] = field(default_factory=dict)
    links: dict[tuple[int, int, str], dict[str, str]] = field(default_factory=dict)
    base_version: int | None = None
    version: int | None = None   # set by the executive when it republishes the applied update

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "agent": self.agent,
            "symbols": [{"id": i, "attributes": dict(a)} for i, a in sorted(self.symbols.items())],
            "links": [{"src": s, "dst": t, "label": l, "attributes": dict(a)}
                      for (s, t, l), a in sorted(self.links.items())]}
        if self.base_version is not None:
            d["base_version"] = self.base_version
        if self.version is not None:
            d["version"] = self.version
        return d

    def apply_to(self, model: WorldModel) -> None:
        """Merge the attributes into ``model`` (in place); a missing symbol or
        link is a ProtocolError naming the entry."""
        try:
            model.merge_attributes(self.symbols, self.links)
        except ModelError as e:
            raise ProtocolError("attributes", str(e)) from None


def encode_attributes(u: AttributeUpdate) -> bytes:
    return pack(u.to_dict())


def decode_attributes(payload: bytes, what: str = "attributes", agent: str | None = None) -> AttributeUpdate:
    """``agent`` as for ``decode_proposal``: the key's name, which the payload's must match."""
    d = unpack(payload, what)
    u = AttributeUpdate(_sender(d, what, agent), base_version=_get(d, what, "base_version", int, False),
                        version=_get(d, what, "version", int, False))
    for i, s in enumerate(_get(d, what, "symbols", list, False, [])):
        at = f"{what}.symbols[{i}]"
        if not isinstance(s, dict):
            raise ProtocolError(at, f"expected a map, got {type(s).__name__}")
        u.symbols[_get(s, at, "id", int)] = _str_map(s.get("attributes"), f"{at}.attributes")
    for i, l in enumerate(_get(d, what, "links", list, False, [])):
        at = f"{what}.links[{i}]"
        if not isinstance(l, dict):
            raise ProtocolError(at, f"expected a map, got {type(l).__name__}")
        key = (_get(l, at, "src", int), _get(l, at, "dst", int), _get(l, at, "label", str))
        u.links[key] = _str_map(l.get("attributes"), f"{at}.attributes")
    if not u.symbols and not u.links:
        raise ProtocolError(what, "no symbols or links to update")
    return u


def _sender(d: dict[Any, Any], what: str, agent: str | None) -> str:
    """Who sent a proposal or update: the key's agent when known (the payload may
    omit it, and may not name another), else the payload's."""
    said = _get(d, what, "agent", str, required=agent is None)
    if agent is not None and said is not None and said != agent:
        raise ProtocolError(f"{what}.agent", f"{said!r:.40} is not the agent its key names ({agent!r})")
    return agent if agent is not None else str(said)


# -- mission --------------------------------------------------------------------

def encode_mission(text: str, **extra: Any) -> bytes:
    return pack({"text": text, **extra})


def decode_mission(payload: bytes, what: str = "mission") -> str:
    return _get(unpack(payload, what), what, "text", str)


def encode_mission_reply(accepted: bool, text: str, reason: str = "", version: int = 0) -> bytes:
    return pack({"accepted": accepted, "text": text, "reason": reason, "version": version})


def decode_mission_reply(payload: bytes, what: str = "mission_reply") -> dict[str, Any]:
    d = unpack(payload, what)
    return {"accepted": _get(d, what, "accepted", bool), "text": _get(d, what, "text", str),
            "reason": _get(d, what, "reason", str, False, ""), "version": _get(d, what, "version", int, False, 0)}


# -- events ---------------------------------------------------------------------

@dataclass
class Event:
    source: str
    event: str
    version: int
    detail: dict[str, Any] = field(default_factory=dict)
    time: float = field(default_factory=time.time)

    def to_dict(self) -> dict[str, Any]:
        return {"time": self.time, "source": self.source, "event": self.event, "version": self.version,
                "detail": dict(self.detail)}


def encode_event(e: Event) -> bytes:
    return pack(e.to_dict())


def decode_event(payload: bytes, what: str = "event") -> Event:
    d = unpack(payload, what)
    return Event(_get(d, what, "source", str), _get(d, what, "event", str), _get(d, what, "version", int),
                 _get(d, what, "detail", dict, False, {}), float(_get(d, what, "time", (int, float))))


# -- planner service ----------------------------------------------------------------

def encode_plan_request(model: WorldModel, mission: str, mode: str = "optimal",
                        time_limit: float | None = None) -> bytes:
    return pack({"model": model.to_dict(), "mission": mission, "mode": mode, "time_limit": time_limit})


def decode_plan_request(payload: bytes, what: str = "plan_request") -> dict[str, Any]:
    d = unpack(payload, what)
    mode = _get(d, what, "mode", str, False, "optimal")
    if mode not in ("optimal", "fast"):
        raise ProtocolError(f"{what}.mode", f"{mode!r} is not 'optimal' or 'fast'")
    tl = _get(d, what, "time_limit", (int, float), False)
    return {"model": _model(_get(d, what, "model", dict), f"{what}.model"),
            "mission": _get(d, what, "mission", str), "mode": mode,
            "time_limit": None if tl is None else float(tl)}


def encode_verify_request(current: WorldModel, proposed: WorldModel, time_limit: float = 1.0) -> bytes:
    return pack({"current": current.to_dict(), "proposed": proposed.to_dict(), "time_limit": time_limit})


def decode_verify_request(payload: bytes, what: str = "verify_request") -> dict[str, Any]:
    d = unpack(payload, what)
    return {"current": _model(_get(d, what, "current", dict), f"{what}.current"),
            "proposed": _model(_get(d, what, "proposed", dict), f"{what}.proposed"),
            "time_limit": _time_limit(_get(d, what, "time_limit", (int, float), False, 1.0), f"{what}.time_limit")}


def _time_limit(v: float, where: str) -> float:
    if not (math.isfinite(v) and v > 0):
        raise ProtocolError(where, f"expected a positive number of seconds, got {v!r}")
    return float(v)


def encode_verify_reply(valid: bool, steps: list[dict[str, Any]], reason: str, seconds: float = 0.0,
                        timed_out: bool = False) -> bytes:
    return pack({"valid": valid, "steps": steps, "reason": reason, "seconds": seconds, "timed_out": timed_out})


def decode_verify_reply(payload: bytes, what: str = "verify_reply") -> dict[str, Any]:
    d = unpack(payload, what)
    return {"valid": _get(d, what, "valid", bool), "steps": _get(d, what, "steps", list, False, []),
            "reason": _get(d, what, "reason", str, False, ""),
            "timed_out": _get(d, what, "timed_out", bool, False, False)}


# -- errors on the wire --------------------------------------------------------------

def encode_error(code: str, reason: str) -> bytes:
    """The body of a query error reply (``reply_err``)."""
    return pack({"code": code, "reason": reason})


# -- agent declaration ---------------------------------------------------------------

def encode_agent_info(name: str, rules: list[str]) -> bytes:
    return pack({"name": name, "rules": sorted(rules)})


def decode_agent_info(payload: bytes, what: str = "agent_info") -> dict[str, Any]:
    d = unpack(payload, what)
    rules = _get(d, what, "rules", list)
    if not all(isinstance(r, str) for r in rules):
        raise ProtocolError(f"{what}.rules", "expected a list of rule names")
    return {"name": _get(d, what, "name", str), "rules": rules}
