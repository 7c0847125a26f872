"""Parser for AGGL grammar files (.aggl), missions (.aggt) and XML targets.

A grammar file is an optional ``key=value`` header ended by ``===``, an
optional ``types { ... } ===`` section (the typed form, mid-2017 on), then
``include(...)`` lines and rules.  Errors carry file, line, column and what was
expected.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterable
from functools import lru_cache
from pathlib import Path
from typing import NotRequired, TypedDict

from lark import Lark, Token, Tree
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from . import formula as F
from .grammar import (
    ORIGINAL,
    ComboPart,
    ComboRule,
    Grammar,
    Location,
    Mission,
    Pattern,
    PatternLink,
    PatternNode,
    Rule,
    Semantics,
    TypeHierarchy,
    is_int,
)
from .worldio import WorldFileError, parse_xml


class GrammarError(ValueError):
    """A grammar, mission or target is malformed; the message says where."""

    def __init__(self, message: str, location: Location | None = None):
        self.location = location
        super().__init__(f"{location}: {message}" if location else message)


@lru_cache(maxsize=1)
def _parser() -> Lark:
    # cache=True keeps the built LALR tables in the temp directory: a fresh
    # process (every `agm plan`) then loads them instead of building them.
    return Lark.open(str(Path(__file__).with_name("aggl.lark")), parser="lalr", start=["start", "mission"],
                     propagate_positions=True, maybe_placeholders=False, cache=True)


_TERMINAL_NAMES = {
    "LBRACE": "'{'", "RBRACE": "'}'", "LPAR": "'('", "RPAR": "')'", "COLON": "':'", "NAME": "a name",
    "ID": "a node id", "NUMBER": "a number", "SIGNED_NUMBER": "a number", "KIND": "'active' or 'passive'",
    "__ANON_0": "'=>'", "__ANON_1": "'->'", "EQUAL": "'='", "DOT": "'.'", "COMMA": "','", "STAR": "'*'",
    "ATOM": "a term", "STRAY": "')'", "INCLUDE": "include(...)", "$END": "end of file",
}


def _expected(names: Iterable[str]) -> str:
    shown = sorted({_TERMINAL_NAMES.get(n, n.lower().strip("_")) for n in names})
    return ", ".join(shown)


def _split_header(text: str) -> tuple[dict[str, str], str]:
    """Return the header properties and the body, the body padded with blank
    lines so that line numbers still refer to the file."""
    lines = text.split("\n")
    for i, line in enumerate(lines):
        if line.strip() == "===":
            # The original drops '#' lines everywhere, the header's included.
            header = [h for h in lines[:i] if not h.strip().startswith("#")]
            if all("=" in h or not h.strip() for h in header):
                props = dict(h.split("=", 1) for h in header if h.strip())
                return ({k.strip(): v.strip() for k, v in props.items()},
                        "\n" * (i + 1) + "\n".join(lines[i + 1:]))
            break
        if line.strip() and "=" not in line and not line.strip().startswith("#"):
            break
    # No header: the old ".agm" form starts with key=value lines and a blank line.
    props, body_start = {}, 0
    for i, line in enumerate(lines):
        s = line.strip()
        if not s:
            continue
        if "=" in s and "{" not in s and "=>" not in s and not s.startswith("#"):
            k, v = s.split("=", 1)
            props[k.strip()] = v.strip()
            body_start = i + 1
        else:
            break
    return props, "\n" * body_start + "\n".join(lines[body_start:])


def _parse_tree(text: str, source: str, start: str = "start") -> Tree[Token]:
    try:
        return _parser().parse(text, start=start)
    except UnexpectedToken as e:
        got = "end of file" if e.token.type == "$END" else repr(str(e.token))
        raise GrammarError(f"syntax error: found {got}, expected {_expected(e.expected)}",
                           Location(source, e.line, e.column)) from None
    except UnexpectedCharacters as e:
        raise GrammarError(f"syntax error: unexpected character {e.char!r}, expected "
                           f"{_expected(e.allowed or ())}", Location(source, e.line, e.column)) from None
    except UnexpectedEOF as e:
        raise GrammarError(f"syntax error: unexpected end of file, expected {_expected(e.expected)}",
                           Location(source, 0)) from None
    except UnexpectedInput as e:  # pragma: no cover - any other lark input error
        raise GrammarError(f"syntax error: {e}", Location(source, getattr(e, "line", 0),
                                                           getattr(e, "column", 0))) from None


_Branch = Token | Tree[Token]   # a child in a parse tree


def _subtree(b: _Branch) -> Tree[Token]:
    """A child that aggl.lark makes a subtree (a rule's match), not a token."""
    assert isinstance(b, Tree), f"expected a subtree, got {b!r}"
    return b


def _token(b: _Branch) -> Token:
    """A child that aggl.lark makes a token (a terminal), not a subtree."""
    assert isinstance(b, Token), f"expected a token, got {b!r}"
    return b


class _Head(TypedDict):
    """A rule's head, as ``_Builder.head`` reads it."""
    active: bool
    cost: float
    success: float
    hierarchical: bool
    dormant: bool
    activates: tuple[str, ...]
    name: NotRequired[str]
    loc: NotRequired[Location]


class _Builder:
    """Turns the lark tree into the grammar model, checking meaning as it goes."""

    def __init__(self, source: str, semantics: Semantics = ORIGINAL):
        self.semantics = semantics
        self.source = source
        self.warnings: list[str] = []

    def loc(self, item: _Branch) -> Location:
        meta = getattr(item, "meta", None)
        if meta is not None and not getattr(meta, "empty", True):
            return Location(self.source, meta.line, meta.column)
        if isinstance(item, Token) and item.line is not None:   # the lexer sets both
            return Location(self.source, item.line, item.column or 0)
        return Location(self.source, 0)

    # -- types --------------------------------------------------------------
    def types(self, tree: Tree[Token] | None) -> TypeHierarchy:
        if tree is None:
            return TypeHierarchy(declared=False)
        th = TypeHierarchy(declared=True)
        decls: list[tuple[list[str], tuple[str, ...], Tree[Token]]] = []
        for d in tree.children:
            decl = _subtree(d)
            names = [str(t) for t in _subtree(decl.children[0]).children]
            parents = tuple(str(t) for t in _subtree(decl.children[1]).children) if len(decl.children) > 1 else ()
            decls.append((names, parents, decl))
        for names, parents, _ in decls:
            for n in names:
                th.add(n, parents)
        for _, parents, decl in decls:
            for p in parents:
                if p not in th.parents:
                    raise GrammarError(f"parent type '{p}' is not declared", self.loc(decl))
        return th

    # -- graphs -------------------------------------------------------------
    def graph(self, tree: Tree[Token], what: str) -> Pattern:
        p = Pattern()
        seen_links: set[tuple[str, str, str, bool]] = set()
        items = [_subtree(c) for c in tree.children]   # node and link
        for item in items:
            if item.data == "node":
                name, typ = str(item.children[0]), str(item.children[1])
                pos: tuple[float, float] | None = None
                if len(item.children) > 2:
                    c = _subtree(item.children[2]).children
                    pos = (float(_token(c[0])), float(_token(c[1])))
                if name in p.nodes:
                    raise GrammarError(f"node '{name}' declared twice in the {what}", self.loc(item))
                p.nodes[name] = PatternNode(name, typ, pos)
        for item in items:
            if item.data == "link":
                src, dst, label = (str(c) for c in item.children[:3])
                negated = len(item.children) > 3
                for end in (src, dst):
                    if end not in p.nodes:
                        raise GrammarError(f"link {src}->{dst}({label}) uses undeclared node '{end}' "
                                           f"in the {what}", self.loc(item))
                if (src, dst, label, negated) in seen_links:
                    continue  # a repeated link is the same link
                if (src, dst, label, not negated) in seen_links:
                    raise GrammarError(f"link {src}->{dst}({label}) is both required and negated "
                                       f"in the {what}", self.loc(item))
                seen_links.add((src, dst, label, negated))
                p.links.append(PatternLink(src, dst, label, negated))
        return p

    # -- formulas -----------------------------------------------------------
    def formula_block(self, tree: Tree[Token] | None, what: str) -> F.Formula | None:
        if tree is None:
            return None
        parts: list[F.Formula] = []
        for item in tree.children:
            if isinstance(item, Token) and item.type == "RPAR":
                # The original parser ignored unbalanced ')' here; real files have them.
                self.warnings.append(f"{self.loc(item)}: ignored unbalanced ')' in {what}")
                continue
            parts.append(self.sexpr(_subtree(item)))
        if not parts:
            return None
        if len(parts) > 1:
            self.warnings.append(f"{self.loc(tree)}: {what} has {len(parts)} formulas: all apply (as one 'and'), "
                                 f"but the original AGM reads only the first; wrap them in (and ...)")
        return parts[0] if len(parts) == 1 else F.And(tuple(parts))

    def sexpr(self, tree: Tree[Token]) -> F.Formula:
        items = [c for c in tree.children if not (isinstance(c, Token) and c.type in ("LPAR", "RPAR"))]
        where = self.loc(tree)
        if not items:
            raise GrammarError("empty formula '()'", where)
        head = items[0]
        if isinstance(head, Tree):
            raise GrammarError("a formula must start with an operator or a link label", where)
        op, args = str(head), items[1:]
        if op in ("and", "or"):
            sub = tuple(self.sexpr(self._need_tree(a, op)) for a in args)
            return F.And(sub) if op == "and" else F.Or(sub)
        if op == "not":
            if len(args) != 1:
                raise GrammarError("'not' takes exactly one formula", where)
            return F.Not(self.sexpr(self._need_tree(args[0], op)))
        if op in ("forall", "exists"):
            vars_: list[tuple[str, str]] = []
            for a in args[:-1]:
                if isinstance(a, Tree) or ":" not in str(a):
                    raise GrammarError(f"'{op}' variables are written name:type, found {a}", where)
                n, t = str(a).split(":", 1)
                vars_.append((n, t))
            if not vars_ or not args or not isinstance(args[-1], Tree):
                raise GrammarError(f"'{op}' needs variables (name:type) and a body formula", where)
            body = self.sexpr(args[-1])
            return (F.Forall if op == "forall" else F.Exists)(tuple(vars_), body)
        if op == "when":
            if len(args) != 2:
                raise GrammarError("'when' takes a condition and an effect", where)
            return F.When(self.sexpr(self._need_tree(args[0], op)), self.sexpr(self._need_tree(args[1], op)))
        if op in ("=", "eq"):  # the original reads both as identity of symbols
            if len(args) != 2 or any(isinstance(a, Tree) for a in args):
                raise GrammarError(f"'{op}' takes two terms", where)
            return F.Eq(str(args[0]), str(args[1]))
        if op == "retype":
            if len(args) != 2 or any(isinstance(a, Tree) for a in args):
                raise GrammarError("'retype' takes a variable and a type: (retype x T)", where)
            return F.Retype(str(args[0]), str(args[1]))
        if op in ("create", "delete"):
            # The original parses these but its planner fails on them (its generated
            # code uses an undefined map); symbols are created and deleted by the RHS.
            raise GrammarError(f"'({op} ...)' in a formula is not supported (nor by the original AGM's "
                               f"planner): {op} symbols in the rule's right-hand side instead", where)
        # A link atom: (label src dst)
        if len(args) != 2 or any(isinstance(a, Tree) for a in args):
            raise GrammarError(f"link atom '({op} ...)' takes two terms, source and destination", where)
        return F.LinkAtom(op, str(args[0]), str(args[1]))

    def _need_tree(self, a: _Branch, op: str) -> Tree[Token]:
        if not isinstance(a, Tree):
            raise GrammarError(f"'{op}' expects formulas, found term '{a}'", self.loc(a))
        return a

    # -- rules --------------------------------------------------------------
    def head(self, tree: Tree[Token]) -> _Head:
        h: _Head = {"active": True, "cost": 1.0, "success": 1.0, "hierarchical": False, "dormant": False,
                    "activates": ()}
        for c in tree.children:
            if isinstance(c, Tree) and c.data == "prefix":
                prefix = _token(c.children[0]).type   # HIERARCHICAL or DORMANT
                if prefix == "HIERARCHICAL":
                    h["hierarchical"] = True
                elif prefix == "DORMANT":
                    h["dormant"] = True
            elif isinstance(c, Token) and c.type == "NAME":
                h["name"] = str(c)
                h["loc"] = self.loc(c)
            elif isinstance(c, Token) and c.type == "KIND":
                h["active"] = str(c) == "active"
            elif isinstance(c, Token) and c.type == "NUMBER":
                h["cost"] = float(c)
            elif isinstance(c, Tree) and c.data == "success":
                p = float(_token(c.children[0]))
                if not 0 < p <= 1:
                    raise GrammarError(f"success probability must be in (0, 1], got {p}", self.loc(c))
                h["success"] = p
            elif isinstance(c, Tree) and c.data == "activates":
                h["activates"] = tuple(str(t) for t in c.children)
            elif isinstance(c, Tree) and c.data == "dormant_mod":
                h["dormant"] = True
            elif isinstance(c, Tree) and c.data == "hierarchical_mod":
                h["hierarchical"] = True
        if h["cost"] < 0:
            raise GrammarError(f"rule cost must not be negative, got {h['cost']}", h["loc"])
        return h

    def rule(self, tree: Tree[Token]) -> Rule:
        h = self.head(_subtree(tree.children[0]))
        lhs = self.graph(_subtree(tree.children[1]), f"left-hand side of '{h['name']}'")
        rhs = self.graph(_subtree(tree.children[2]), f"right-hand side of '{h['name']}'")
        pre: F.Formula | None = None
        eff: F.Formula | None = None
        for c in map(_subtree, tree.children[3:]):   # precondition and effect
            if c.data == "precondition":
                pre = self.formula_block(c, f"precondition of '{h['name']}'")
            else:
                eff = self.formula_block(c, f"effect of '{h['name']}'")
        return Rule(name=h["name"], lhs=lhs, rhs=rhs, active=h["active"], cost=h["cost"],
                    success=h["success"], hierarchical=h["hierarchical"], dormant=h["dormant"],
                    activates=h["activates"], precondition=pre, effect=eff, location=h["loc"],
                    semantics=self.semantics)

    def combo(self, tree: Tree[Token]) -> ComboRule:
        h = self.head(_subtree(tree.children[0]))
        parts: list[ComboPart] = []
        where: list[list[tuple[str, str]]] = []
        for c in map(_subtree, tree.children[1:]):   # combo_part and equality
            if c.data == "combo_part":
                toks = c.children
                parts.append(ComboPart(str(toks[0]), str(toks[1]), len(toks) > 2))
            elif c.data == "equality":
                where.append([(str(r.children[0]), str(r.children[1])) for r in map(_subtree, c.children)])
        aliases = [p.alias for p in parts]
        if len(set(aliases)) != len(aliases):
            raise GrammarError(f"combo rule '{h['name']}' uses an alias twice", h["loc"])
        return ComboRule(name=h["name"], parts=parts, where=where, active=h["active"], cost=h["cost"],
                         success=h["success"], hierarchical=h["hierarchical"], dormant=h["dormant"],
                         activates=h["activates"], location=h["loc"], semantics=self.semantics)


def parse_grammar(text: str, source: str = "<string>", search_path: list[str] | None = None,
                  _seen: tuple[str, ...] = ()) -> Grammar:
    """Parse AGGL text.  ``include(...)`` is resolved relative to the including
    file first, then along ``search_path`` (absolute paths from other machines
    are looked up by file name the same way)."""
    try:
        return _parse_grammar(text, source, search_path, _seen)
    except RecursionError:
        raise GrammarError(f"{source}: formulas nested too deeply (more than Python's recursion allows)") \
            from None


def _parse_grammar(text: str, source: str, search_path: list[str] | None, _seen: tuple[str, ...]) -> Grammar:
    props, body = _split_header(text)
    tree = _parse_tree(body, source)
    try:
        semantics = Semantics.from_properties(props)
    except ValueError as e:
        raise GrammarError(f"{source}: {e}") from None
    b = _Builder(source, semantics)
    types_tree = next((c for c in tree.children if isinstance(c, Tree) and c.data == "types_section"), None)
    types = b.types(types_tree)
    rules: dict[str, Rule | ComboRule] = {}
    warnings: list[str] = []
    for item in tree.children:
        if isinstance(item, Tree) and item.data == "types_section":
            continue
        if isinstance(item, Tree) and item.data == "include":
            tok = _token(item.children[0])
            here = b.loc(tok)
            target = str(tok)[str(tok).index("(") + 1:-1].strip()
            path = _resolve_include(target, source, search_path or [], here)
            if str(path) in _seen:
                raise GrammarError(f"include cycle through {path}", here)
            inc = load_grammar(path, search_path, _seen + (source,))
            warnings += inc.warnings
            for name, r in inc.rules.items():
                if name in rules:
                    _same_or_fail(rules[name], r, f"included at {here}")
                    b.warnings.append(f"{r.location}: rule '{name}' (included at {here}) repeats its "
                                      f"definition at {rules[name].location} word for word; the repeat is ignored")
                    continue
                rules[name] = r
            for t, parents in inc.types.parents.items():
                types.add(t, parents)
            if inc.types.declared:
                types.declared = True
            continue
        item = _subtree(item)   # a rule or a combo
        r = b.rule(item) if item.data == "rule" else b.combo(item)
        if r.name in rules:
            first = rules[r.name]
            _same_or_fail(first, r)
            b.warnings.append(f"{r.location}: rule '{r.name}' repeats its definition at "
                              f"{first.location} word for word; the repeat is ignored")
            continue
        rules[r.name] = r
    g = Grammar(name=props.get("name", Path(source).stem), types=types, rules=rules, properties=props,
                source=source, warnings=warnings + b.warnings, semantics=semantics)
    check_grammar(g)
    return g


def _same_or_fail(first: Rule | ComboRule, again: Rule | ComboRule, how: str = "") -> None:
    """A rule defined twice must be the same word for word (then the repeat is
    ignored, with a warning); a different redefinition is an error naming both."""
    if dataclasses.replace(first, location=None) != dataclasses.replace(again, location=None):
        raise GrammarError(f"rule '{again.name}' is defined twice, differently: at {again.location}"
                           f"{' (' + how + ')' if how else ''} and at {first.location}", again.location)


def _resolve_include(target: str, source: str, search_path: list[str], where: Location) -> Path:
    here = Path(source).parent if source != "<string>" else Path.cwd()
    candidates = [Path(target)] if os.path.isabs(target) else [here / target]
    name = Path(target).name
    candidates += [here / name] + [Path(d) / target for d in search_path] + [Path(d) / name for d in search_path]
    for c in candidates:
        if c.is_file():
            return c
    looked = ", ".join(dict.fromkeys(str(c) for c in candidates))
    raise GrammarError(f"included file '{target}' not found (looked in: {looked})", where)


def check_grammar(g: Grammar) -> None:
    """Checks that make a grammar unusable (as opposed to lint warnings)."""
    for r in g.rules.values():
        if isinstance(r, ComboRule):
            aliases: dict[str, Rule] = {}
            for part in r.parts:
                sub = g.rules.get(part.rule)
                if sub is None:
                    raise GrammarError(f"combo rule '{r.name}' uses unknown rule '{part.rule}'", r.location)
                if isinstance(sub, ComboRule):
                    raise GrammarError(f"combo rule '{r.name}' nests combo rule '{part.rule}'", r.location)
                aliases[part.alias] = sub
            for eq in r.where:
                for alias, var in eq:
                    if alias not in aliases:
                        raise GrammarError(f"combo rule '{r.name}': unknown alias '{alias}' in where:",
                                           r.location)
                    if var not in aliases[alias].variables:
                        raise GrammarError(f"combo rule '{r.name}': rule '{aliases[alias].name}' has no "
                                           f"variable '{var}'", r.location)
            continue
        for side in (r.lhs, r.rhs):
            for n in side.nodes.values():
                if not g.types.known(n.type):
                    raise GrammarError(f"rule '{r.name}': node '{n.name}' has undeclared type '{n.type}'",
                                       r.location)
        if r.effect is not None:
            bad = _not_an_effect(r.effect)
            if bad is not None:
                raise GrammarError(f"rule '{r.name}': effect {F.to_text(bad)} cannot be an effect (effects are "
                                   f"links, (not link), and, forall, when, retype)", r.location)
        for f, what in ((r.precondition, "precondition"), (r.effect, "effect")):
            if f is None:
                continue
            bound = set(r.variables)
            for v, t in F.quantified_types(f).items():
                if not g.types.known(t):
                    raise GrammarError(f"rule '{r.name}': {what} variable '{v}' has undeclared type '{t}'",
                                       r.location)
            for term in F.free_terms(f):
                if term not in bound and not is_int(term):
                    raise GrammarError(f"rule '{r.name}': {what} uses unknown variable '{term}'", r.location)
            for rt in F.retypes(f):
                if what == "precondition":
                    raise GrammarError(f"rule '{r.name}': {F.to_text(rt)} is an effect, not a precondition",
                                       r.location)
                if not g.types.known(rt.type):
                    raise GrammarError(f"rule '{r.name}': {F.to_text(rt)} names undeclared type '{rt.type}'",
                                       r.location)
    for r in g.rules.values():
        for a in r.activates:
            if a not in g.rules:
                raise GrammarError(f"rule '{r.name}' activates unknown rule '{a}'", r.location)


def _not_an_effect(f: F.Formula) -> F.Formula | None:
    """The first part of ``f`` that is no effect (the original's planner
    mis-generates or rejects these: ``(not (and ...))``, ``or``, ``=``)."""
    if isinstance(f, (F.LinkAtom, F.Retype)):
        return None
    if isinstance(f, F.Not):
        return None if isinstance(f.arg, F.LinkAtom) else f
    if isinstance(f, F.And):
        return next((b for b in map(_not_an_effect, f.args) if b is not None), None)
    if isinstance(f, F.Forall):
        return _not_an_effect(f.body)
    if isinstance(f, F.When):
        return _not_an_effect(f.effect)
    return f


def load_grammar(path: str | os.PathLike[str], search_path: list[str] | None = None,
                 _seen: tuple[str, ...] = ()) -> Grammar:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except OSError as e:
        raise GrammarError(f"{p}: cannot read grammar file: {e.strerror}") from None
    env = os.environ.get("AGM_GRAMMAR_PATH")
    sp = list(search_path or []) + (env.split(os.pathsep) if env else [])
    return parse_grammar(text, str(p), sp, _seen)


# -- missions -----------------------------------------------------------------

def parse_mission(text: str, source: str = "<string>") -> Mission:
    """Parse an ``.aggt`` mission: a graph block, optionally followed by
    ``precondition { ... }``."""
    try:
        return _parse_mission(text, source)
    except RecursionError:
        raise GrammarError(f"{source}: mission precondition nested too deeply") from None


def _parse_mission(text: str, source: str) -> Mission:
    props, body = _split_header(text)
    tree = _parse_tree(body, source, start="mission")
    b = _Builder(source)
    pattern = b.graph(_subtree(tree.children[0]), "mission")
    pre = b.formula_block(_subtree(tree.children[1]), "mission precondition") if len(tree.children) > 1 else None
    return Mission(pattern=pattern, precondition=pre, source=source)


def mission_from_xml(text: str, source: str = "<string>") -> Mission:
    """Read the older XML target form: an <AGMModel> whose numeric ids are
    constants and other ids variables."""
    try:
        root = parse_xml(text, source)
    except WorldFileError as e:
        raise GrammarError(str(e)) from None
    if root.tag != "AGMModel":
        raise GrammarError(f"expected <AGMModel>, found <{root.tag}>", Location(source, root.line))
    p = Pattern()
    for el in root.children:
        if el.tag == "symbol":
            sid, typ = el.attrs.get("id", "").strip(), el.attrs.get("type", "").strip()
            if not sid or not typ:
                raise GrammarError("target symbol needs 'id' and 'type'", Location(source, el.line))
            if sid in p.nodes:
                raise GrammarError(f"target symbol '{sid}' declared twice", Location(source, el.line))
            p.nodes[sid] = PatternNode(sid, typ)
    for el in root.children:
        if el.tag == "link":
            src, dst = el.attrs.get("src", "").strip(), el.attrs.get("dst", "").strip()
            label = el.attrs.get("label", "").strip()
            for end in (src, dst):
                if end not in p.nodes:
                    raise GrammarError(f"target link {src}->{dst}({label}) uses undeclared symbol '{end}'",
                                       Location(source, el.line))
            negated = el.attrs.get("enabled", "true").lower() == "false"
            p.links.append(PatternLink(src, dst, label, negated))
        elif el.tag != "symbol":
            raise GrammarError(f"unexpected <{el.tag}> in target", Location(source, el.line))
    return Mission(pattern=p, source=source)


def load_mission(path: str | os.PathLike[str]) -> Mission:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except OSError as e:
        raise GrammarError(f"{p}: cannot read mission file: {e.strerror}") from None
    if p.suffix.lower() == ".xml" or text.lstrip().startswith("<"):
        return mission_from_xml(text, str(p))
    return parse_mission(text, str(p))
