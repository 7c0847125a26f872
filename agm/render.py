"""Pictures of world models, rules, missions, grammars and plans.

Each ``*_graph`` function builds a graphviz source (the ``graphviz`` package)
and leaves the layout to ``dot``.  Colours say what a rule does: created
green, deleted red, retyped orange (labelled ``old → new``), and a ``¬`` link
is one that must be absent (LHS); on the RHS it is drawn as the grammar reads
it (created, as the original does, or absent afterwards).  Every
node and edge also carries an SVG ``class`` (``created``, ``deleted``, ...)
so that a picture can be checked, or styled, without reading colours.

``editor=True`` places pattern nodes at the original editor's coordinates
(``r:robot(0,150)``) with ``neato``, when every node has them.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import graphviz  # ships no type hints: its graphs are Any here

from .grammar import ComboRule, Grammar, Mission, Pattern, Rule
from .model import GEOMETRIC_LABELS, WorldModel
from .plans import Step

# role -> (line colour, fill colour)
STYLE = {
    "kept": ("#455a64", "#eceff1"),
    "created": ("#2e7d32", "#c8e6c9"),
    "deleted": ("#c62828", "#ffcdd2"),
    "retyped": ("#e65100", "#ffe0b2"),
    "absent": ("#757575", "#ffffff"),
    "variable": ("#1565c0", "#e3f2fd"),
    "constant": ("#455a64", "#eceff1"),
    "geometry": ("#9e9e9e", "#fafafa"),
}
LEGEND = {
    "rule": [("kept", "kept"), ("created", "created"), ("deleted", "deleted"), ("retyped", "retyped (old → new)"),
             ("absent", "¬ link (dashed): on the LHS it must be absent; on the RHS it is removed if present")],
    "mission": [("constant", "constant: an existing symbol (its id)"), ("variable", "variable: any symbol"),
                ("absent", "¬ link: must be absent")],
    "plan": [("kept", "unchanged"), ("created", "created by the step"), ("retyped", "retyped by the step")],
}
FORMATS = {".svg": "svg", ".png": "png", ".pdf": "pdf", ".dot": "dot", ".gv": "dot"}
FONT = "DejaVu Sans,Helvetica,Arial,sans-serif"


class RenderError(ValueError):
    """A picture cannot be made: an unknown format, no dot program, a plan that does not apply."""


# -- building blocks ---------------------------------------------------------

def new_graph(name: str = "agm", title: str | None = None, engine: str = "dot") -> graphviz.Digraph:
    g = graphviz.Digraph(name, engine=engine)
    g.attr(fontname=FONT, fontsize="12", labelloc="t", compound="true", nodesep="0.3",
           ranksep="0.4")
    if title:
        g.attr(label=title, fontsize="16")
    g.attr("node", fontname=FONT, fontsize="11", shape="box", style="rounded,filled", penwidth="1.4")
    g.attr("edge", fontname=FONT, fontsize="10", arrowsize="0.7")
    return g


def _node(g: graphviz.Digraph, nid: str, label: str, role: str, tooltip: str = "", **kw: str) -> None:
    line, fill = STYLE[role]
    if role == "variable":  # told apart from constants without colour too
        kw.setdefault("style", "rounded,filled,dashed")
    g.node(nid, graphviz.nohtml(label), color=line, fillcolor=fill, fontcolor=line if role != "kept" else "#212121",
           tooltip=tooltip or label.replace("\n", " "), **{"class": role}, **kw)


def _edge(g: graphviz.Digraph, src: str, dst: str, label: str, role: str, negated: bool = False) -> None:
    line, _ = STYLE[role]
    g.edge(src, dst, graphviz.nohtml(("¬" if negated else "") + label), color=line, fontcolor=line,
           style="dashed" if negated or role == "geometry" else "solid",
           penwidth="2" if role in ("created", "deleted") else "1.2", **{"class": role})


def legend(g: graphviz.Digraph, kind: str, name: str = "legend", pos: str | None = None) -> None:
    rows = "".join(f'<TR><TD BGCOLOR="{STYLE[r][1]}" COLOR="{STYLE[r][0]}" BORDER="1" WIDTH="18"></TD>'
                   f'<TD ALIGN="LEFT"><FONT COLOR="{STYLE[r][0]}">{text}</FONT></TD></TR>'
                   for r, text in LEGEND[kind])
    g.node(name, f'<<TABLE BORDER="0" CELLSPACING="3"><TR><TD COLSPAN="2"><B>legend</B></TD></TR>{rows}</TABLE>>',
           shape="plaintext", style="", **{"class": "legend"}, **({"pos": pos} if pos else {}))


def _sym_label(sid: int, stype: str) -> str:
    return f"{sid}\n{stype}"


def _editor_pos(pattern: Pattern, dx: float = 0.0) -> dict[str, str] | None:
    """Pinned neato positions (points; the editor's y grows downwards)."""
    pos = {k: n.pos for k, n in pattern.nodes.items() if n.pos is not None}
    if not pattern.nodes or len(pos) < len(pattern.nodes):
        return None
    return {k: f"{x + dx:g},{0.0 - y:g}!" for k, (x, y) in pos.items()}


def _anchored(g: graphviz.Digraph, prefix: str, ids: list[str]) -> tuple[str, str]:
    """Invisible top and bottom points around ``ids``, so that blocks can be
    stacked in order without their own links deciding where they go."""
    top, bottom = f"{prefix}^top", f"{prefix}^bottom"
    for a in (top, bottom):
        g.node(a, "", shape="point", style="invis", width="0", height="0")
    for i in ids:
        g.edge(top, i, style="invis")
        g.edge(i, bottom, style="invis")
    return top, bottom


# -- world models ----------------------------------------------------------------

def add_model(g: graphviz.Digraph, model: WorldModel, prefix: str = "", roles: dict[int, str] | None = None,
              retyped: dict[int, str] | None = None) -> list[str]:
    """The model's symbols and links into ``g`` (a graph or cluster); node ids
    (and their SVG ids) are ``prefix + id``.  ``roles`` colours symbols (plan steps)."""
    roles, retyped = roles or {}, retyped or {}
    for s in sorted(model.symbols.values(), key=lambda s: s.id):
        attrs = "\n".join(f"{k} = {v}" for k, v in sorted(s.attributes.items()))
        label = _sym_label(s.id, f"{retyped[s.id]} → {s.type}" if s.id in retyped else s.type)
        _node(g, f"{prefix}{s.id}", label, roles.get(s.id, "kept"), id=f"{prefix}{s.id}",
              tooltip=f"{s.id}: {s.type}" + (f"\n{attrs}" if attrs else ""))
    # One arrow per pair and kind of link, its labels stacked: models often
    # join two symbols by several labels (robot -> room: in, walls, yaw).
    arrows: dict[tuple[int, int, str], list[str]] = {}
    for l in sorted(model.links.values(), key=lambda l: l.key):
        role = "geometry" if l.label in GEOMETRIC_LABELS else "kept"
        arrows.setdefault((l.src, l.dst, role), []).append(l.label)
    for (src, dst, role), labels in arrows.items():
        _edge(g, f"{prefix}{src}", f"{prefix}{dst}", "\n".join(labels), role)
    return [f"{prefix}{i}" for i in sorted(model.symbols)]


def model_graph(model: WorldModel, title: str | None = None) -> graphviz.Digraph:
    g = new_graph("model", title if title is not None else f"world model v{model.version}: "
                  f"{len(model.symbols)} symbols, {len(model.links)} links")
    add_model(g, model, "s")
    return g


# -- rules -----------------------------------------------------------------------

def _rule_title(rule: Rule | ComboRule) -> str:
    bits = [f"active({int(rule.active)})", f"cost {rule.cost:g}"]
    if rule.success != 1.0:
        bits.append(f"success {rule.success:g}")
    if rule.hierarchical:
        bits.append("hierarchical")
    if rule.dormant:
        bits.append("dormant")
    if isinstance(rule, Rule) and rule.precondition is not None:
        bits.append("precondition")
    if isinstance(rule, Rule) and rule.effect is not None:
        bits.append("effect")
    return f"{rule.name}   [{', '.join(bits)}]"


def _add_side(c: graphviz.Digraph, rule: Rule, side: str, prefix: str, pos: dict[str, str] | None) -> list[str]:
    pat = rule.lhs if side == "L" else rule.rhs
    ids: list[str] = []
    for k, n in pat.nodes.items():
        if side == "L":
            role = "deleted" if k in rule.deleted else "retyped" if k in rule.retyped else "kept"
            label = f"{k}\n{n.type}"
        elif k in rule.created:
            role, label = "created", f"{k}\n{n.type}"
        elif k in rule.retyped:
            role, label = "retyped", f"{k}\n{rule.lhs.nodes[k].type} → {n.type}"
        else:
            role, label = "kept", f"{k}\n{n.type}"
        extra = {"pos": pos[k]} if pos else {}
        _node(c, prefix + k, label, role, tooltip=f"{k}: {n.type} ({role})", **extra)
        ids.append(prefix + k)
    deleted, created = set(rule.links_deleted), set(rule.links_created)
    for l in pat.links:
        if l.negated and side == "R" and l.key in created:
            role = "created"  # the original ignores an RHS star (agm.grammar.Semantics)
        elif l.negated:
            role = "deleted" if side == "R" and l.key in deleted else "absent"
        elif side == "L":
            role = "deleted" if l.key in deleted else "kept"
        else:
            role = "created" if l.key in created else "kept"
        _edge(c, prefix + l.src, prefix + l.dst, l.label, role, l.negated)
    return ids


def add_rule(g: graphviz.Digraph, rule: Rule | ComboRule, prefix: str, editor: bool = False) -> list[str]:
    """One rule as a cluster (LHS ⇒ RHS) in ``g``; returns its node ids.
    ``editor``: pin nodes at the editor's coordinates (for neato)."""
    if editor and isinstance(rule, Rule):
        return _rule_body(g, rule, prefix, True)
    with g.subgraph(name=f"cluster_{prefix}") as c:
        c.attr(label=_rule_title(rule), style="rounded", color="#90a4ae", fontsize="13", labeljust="l")
        if isinstance(rule, ComboRule):
            parts = "\n".join(f"{p.rule} as {p.alias}{' (optional)' if p.optional else ''}" for p in rule.parts)
            where = "\n".join(" = ".join(f"{a}.{v}" for a, v in cls) for cls in rule.where)
            c.node(prefix + "combo", f"combo of\n{parts}" + (f"\nwhere\n{where}" if where else ""),
                   shape="note", style="filled", fillcolor="#fffde7", color="#9e9d24", **{"class": "combo"})
            return [prefix + "combo"]
        return _rule_body(c, rule, prefix, False)


def _rule_body(c: graphviz.Digraph, rule: Rule, prefix: str, editor: bool) -> list[str]:
    gap = 220.0
    dx = _span(rule.lhs)[1] - _span(rule.rhs)[0] + gap
    lpos = _editor_pos(rule.lhs) if editor else None
    rpos = _editor_pos(rule.rhs, dx) if editor else None
    ids: list[str] = []
    # neato draws cluster boxes through the nodes: with editor positions, headings instead
    kind = "" if editor else "cluster_"
    with c.subgraph(name=f"{kind}{prefix}L") as lc:
        lc.attr(label="LHS", style="dashed,rounded", color="#b0bec5", fontsize="11")
        ids += _add_side(lc, rule, "L", prefix + "L_", lpos)
    arrow = {"pos": f"{_span(rule.lhs)[1] + gap / 2:g},{-_mid_y(rule.lhs):g}!"} if editor else {}
    c.node(prefix + "=>", "⇒", shape="plaintext", style="", fontsize="28", **arrow)
    with c.subgraph(name=f"{kind}{prefix}R") as rc:
        rc.attr(label="RHS", style="dashed,rounded", color="#b0bec5", fontsize="11")
        ids += _add_side(rc, rule, "R", prefix + "R_", rpos)
    if editor:
        top = min(n.pos[1] for p in (rule.lhs, rule.rhs) for n in p.nodes.values() if n.pos is not None) - 60
        for side, (x0, x1) in (("LHS", _span(rule.lhs)), ("RHS", [x + dx for x in _span(rule.rhs)])):
            c.node(f"{prefix}{side}", side, shape="plaintext", style="", fontcolor="#78909c",
                   pos=f"{(x0 + x1) / 2:g},{-top:g}!")
    else:
        # Laid out left to right: every LHS node before the arrow, every RHS node after it.
        for i in ids:
            a, b = (i, prefix + "=>") if i.startswith(prefix + "L_") else (prefix + "=>", i)
            c.edge(a, b, style="invis")
    return ids + [prefix + "=>"]


def _span(p: Pattern) -> tuple[float, float]:
    xs = [n.pos[0] for n in p.nodes.values() if n.pos is not None] or [0.0]
    return min(xs), max(xs)


def _mid_y(p: Pattern) -> float:
    ys = [n.pos[1] for n in p.nodes.values() if n.pos is not None]
    return (min(ys) + max(ys)) / 2 if ys else 0.0


def rule_graph(rule: Rule | ComboRule, editor: bool = False) -> graphviz.Digraph:
    use_editor = editor and isinstance(rule, Rule) and bool(_editor_pos(rule.lhs) and _editor_pos(rule.rhs))
    g = new_graph(f"rule_{rule.name}", _rule_title(rule) if use_editor else None,
                  engine="neato" if use_editor else "dot")
    g.attr(**({"inputscale": "72", "splines": "true", "overlap": "false"} if use_editor else {"rankdir": "LR"}))
    legend(g, "rule", pos=_below(rule.lhs, rule.rhs) if use_editor and isinstance(rule, Rule) else None)
    add_rule(g, rule, "r", use_editor)
    return g


def _below(*patterns: Pattern) -> str:
    ys = [n.pos[1] for p in patterns for n in p.nodes.values() if n.pos is not None]
    xs = [n.pos[0] for n in patterns[0].nodes.values() if n.pos is not None]
    return f"{min(xs) + 120:g},{-(max(ys) + 130):g}!"


def grammar_graph(grammar: Grammar) -> graphviz.Digraph:
    """Every rule, one cluster each, stacked in the file's order."""
    types = f", {len(grammar.types.names())} types" if grammar.types.declared else ""
    g = new_graph("grammar", f"grammar {grammar.name}: {len(grammar.rules)} rules{types}")
    g.attr(rankdir="LR")
    legend(g, "rule")
    # Left to right, dot stacks unconnected parts bottom-up in input order:
    # give it the rules last first so that they read top-down in file order.
    for i, rule in reversed(list(enumerate(grammar.rules.values()))):
        add_rule(g, rule, f"g{i}_")
    return g


# -- missions ------------------------------------------------------------------------

def mission_graph(mission: Mission, editor: bool = False) -> graphviz.Digraph:
    pos = _editor_pos(mission.pattern) if editor else None
    g = new_graph("mission", f"mission {Path(mission.source).name}" +
                  (" (with a precondition)" if mission.precondition is not None else ""),
                  engine="neato" if pos else "dot")
    if pos:
        g.attr(inputscale="72", splines="true", overlap="false")
    consts = set(mission.constants)
    for k, n in mission.pattern.nodes.items():
        role = "constant" if k in consts else "variable"
        _node(g, "m" + k, f"{k}\n{n.type}", role, tooltip=f"{k}: {n.type} ({role})",
              **({"pos": pos[k]} if pos else {}))
    for l in mission.pattern.links:
        _edge(g, "m" + l.src, "m" + l.dst, l.label, "absent" if l.negated else "kept", l.negated)
    legend(g, "mission", pos=_below(mission.pattern) if pos else None)
    return g


# -- plans ---------------------------------------------------------------------------

def plan_models(grammar: Grammar, world: WorldModel, steps: Sequence[Step]) -> list[WorldModel]:
    """The models a plan goes through: the world, then one after each step."""
    from .rewrite import Engine, apply_to_model

    engine = Engine.for_grammar(grammar)
    models = [world]
    for i, step in enumerate(steps, 1):
        try:
            models.append(apply_to_model(engine, models[-1], step))
        except ValueError as e:
            raise RenderError(f"plan step {i} ({step}) does not apply: {e}") from None
    return models


def plan_graph(grammar: Grammar, world: WorldModel, steps: Sequence[Step], title: str | None = None,
               columns: int = 4) -> graphviz.Digraph:
    """The plan as the sequence of models it goes through, ``columns`` to a
    row: each model is labelled with the step that made it (rule and
    parameters) and marks what that step created or retyped."""
    models = plan_models(grammar, world, steps)
    g = new_graph("plan", title or f"plan: {len(steps)} steps")
    legend(g, "plan")
    above: list[str] = ["legend"]
    prev: WorldModel | None = None
    prev_top: str | None = None
    for i, m in enumerate(models):
        if i % columns == 0:
            # a row starts below every model of the row before
            sep = f"row{i // columns}"
            g.node(sep, "", shape="point", style="invis", width="0", height="0")
            for a in above:
                g.edge(a, sep, style="invis")
            above, prev_top = [], None
        roles: dict[int, str] = {}
        retyped: dict[int, str] = {}
        if prev is not None:
            for sid, s in m.symbols.items():
                if sid not in prev.symbols:
                    roles[sid] = "created"
                elif prev.symbols[sid].type != s.type:
                    roles[sid], retyped[sid] = "retyped", prev.symbols[sid].type
        if i == 0:
            label = "initial model"
        else:
            st = steps[i - 1]
            label = f"{i}. {st.rule}({', '.join(f'{k}={v}' for k, v in sorted(st.params.items()))})"
        with g.subgraph(name=f"cluster_p{i}") as c:
            c.attr(label=label, style="rounded", color="#90a4ae", labeljust="l", fontcolor="#0d47a1",
                   **{"class": "step"})
            top, bottom = _anchored(c, f"p{i}", add_model(c, m, f"p{i}_", roles, retyped))
        g.edge(sep, top, style="invis")
        if prev_top is not None:  # same rank: keeps the row in order, and points to the next model
            g.edge(prev_top, top, ltail=f"cluster_p{i - 1}", lhead=f"cluster_p{i}", color="#1565c0",
                   penwidth="2", minlen="0")
        above.append(bottom)
        prev, prev_top = m, top
    return g


# -- input ----------------------------------------------------------------------------

def load_any(path: str | os.PathLike[str],
             search_path: list[str] | None = None) -> tuple[str, Grammar | WorldModel | Mission]:
    """("grammar" | "world" | "mission", the loaded object), told apart by
    loading: ``.json`` is a world, ``.aggt`` a mission, XML a world unless its
    ids are variables (the older XML mission form), anything else a grammar
    or, failing that, a mission."""
    from .aggl import GrammarError, load_grammar, load_mission
    from .worldio import WorldFileError, load_world

    p = Path(path)
    ext = p.suffix.lower()
    if ext == ".plan":
        raise RenderError(f"{p}: a plan is drawn with --plan GRAMMAR WORLD {p.name}")
    if ext == ".json":
        return "world", load_world(p)
    if ext == ".aggt":
        return "mission", load_mission(p)
    try:
        head = p.read_text(encoding="utf-8", errors="replace").lstrip()[:1]
    except OSError as e:
        raise RenderError(f"{p}: cannot read: {e.strerror}") from None
    if head == "<":
        try:
            return "world", load_world(p)
        except WorldFileError as e:
            try:
                return "mission", load_mission(p)
            except GrammarError:
                raise e from None
    try:
        return "grammar", load_grammar(p, search_path)
    except GrammarError as e:
        try:
            return "mission", load_mission(p)
        except GrammarError:
            raise e from None


# -- output ---------------------------------------------------------------------------

def format_for(path: str | os.PathLike[str]) -> str:
    ext = Path(path).suffix.lower()
    if ext not in FORMATS:
        raise RenderError(f"{path}: unknown picture format {ext or '(no extension)'!r}; "
                          f"use one of {', '.join(FORMATS)}")
    return FORMATS[ext]


def to_bytes(g: graphviz.Digraph, fmt: str = "svg") -> bytes:
    """The picture in ``fmt`` (svg, png, pdf) or the dot source (``dot``)."""
    if fmt == "dot":
        source: str = g.source
        return source.encode("utf-8")
    try:
        data: bytes = g.pipe(format=fmt, quiet=True)
        return data
    except graphviz.ExecutableNotFound:
        raise RenderError(f"graphviz's '{g.engine}' program was not found on PATH "
                          "(install graphviz, e.g. apt-get install graphviz)") from None
    except graphviz.CalledProcessError as e:
        err = (e.stderr or b"").decode(errors="replace").strip()
        raise RenderError(f"{g.engine} failed (exit {e.returncode}): {err[:500]}") from None


def save(g: graphviz.Digraph, path: str | os.PathLike[str]) -> Path:
    p = Path(path)
    data = to_bytes(g, format_for(p))
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, p)
    return p
