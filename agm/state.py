"""The planning state: a world model's structure, immutable and hashable.

Search creates many of these, so they are lean: a dict of types, a frozenset of
link keys, and indexes built on first use.  ``key()`` identifies a state up to
renaming of the symbols created during search (ids >= ``base``), so that
"detect obstacle, then another" reached in two orders is one state.

The caches are State's own: a rule application makes its successor with
``derive`` (and a combo's activation with ``with_activated``), which carry
over what the parent has computed; nothing outside this module touches them.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Collection, Iterable, Set
from operator import attrgetter
from typing import Literal

from .model import LinkKey, WorldModel, without_geometry

# Where a symbol created during search came from: (rule, RHS node, the LHS
# symbols the rule linked it to: a created one by its own origin while the
# nesting stays within ORIGIN_DEPTH origins in all, else by its id).
Origin = tuple[str, str, tuple["int | Origin", ...]]
ORIGIN_DEPTH = 3


def origin_size(o: Origin) -> int:
    """How many origins ``o`` nests, itself included."""
    return 1 + sum(origin_size(e) for e in o[2] if isinstance(e, tuple))
IndexKey = tuple[int, str]


class LinkIndex:
    """A link index laid over another: the keys a step changed (a key changed to
    no ends holds an empty set), then the index below.  A state derived from
    another builds its indexes this way instead of copying the parent's, so
    that deriving costs what changed, not the size of the model; past
    MAX_LAYERS layers they are flattened into a dict again (lookups stay short,
    and the copy is paid once per MAX_LAYERS steps).  Read with ``get`` only."""
    __slots__ = ("top", "below", "depth", "reads_left")

    def __init__(self, top: dict[IndexKey, set[int]], below: Index | None):
        self.top = top
        self.below = below
        self.depth: int = below.depth + 1 if isinstance(below, LinkIndex) else 1   # 0: flattened (no below)
        # An index read this often (a search matching every rule on its state) is
        # flattened: a dict's get is several times cheaper than going down layers.
        self.reads_left = MAX_LAYERED_READS

    def get(self, key: IndexKey, default: Collection[int] = ()) -> Collection[int]:
        below = self.below
        if below is None:      # flattened
            return self.top.get(key, default)
        self.reads_left -= 1
        if self.reads_left < 0:
            self.top, self.below, self.depth = self.flat(), None, 0
            return self.top.get(key, default)
        v = self.top.get(key)
        if v is None:
            return below.get(key, default)
        return v or default

    def __eq__(self, other: object) -> bool:   # (as the dict it stands for)
        if isinstance(other, LinkIndex):
            other = other.flat()
        return isinstance(other, dict) and self.flat() == other

    __hash__ = None  # type: ignore[assignment]   # (mutable, as a dict)

    def flat(self) -> dict[IndexKey, set[int]]:
        layers = []
        x: Index = self
        while isinstance(x, LinkIndex) and x.below is not None:
            layers.append(x.top)
            x = x.below
        out = dict(x.top if isinstance(x, LinkIndex) else x)     # (a flattened index: its dict)
        for top in reversed(layers):
            for k, v in top.items():
                if v:
                    out[k] = v
                else:
                    out.pop(k, None)
        return out


# A link index: (symbol, label) -> the symbols at the other end, read with ``get``
# (a plain dict once built or flattened; layered while derived).
Index = dict[IndexKey, set[int]] | LinkIndex
MAX_LAYERS = 8
LAYER_FROM = 1024  # indexes with fewer keys are copied and patched, not layered
MAX_LAYERED_READS = 512
# ``State.key()``: (types, links among original symbols, links touching
# created symbols, activated rules), created symbols renamed -1, -2, ...
StateKey = tuple[frozenset[tuple[int, str]], frozenset[LinkKey], frozenset[LinkKey], frozenset[str]]

_NO_ORIGIN: dict[int, Origin] = {}
_EMPTY: frozenset[LinkKey] = frozenset()
_new = object.__new__


class State:
    __slots__ = ("types", "links", "next_id", "base", "activated", "origin", "_out", "_in", "_bytype", "_key",
                 "_touch", "_tkey", "_delta", "_retyped", "_ldiff", "_btfrom", "unmatched", "_inv")
    types: dict[int, str]
    links: frozenset[LinkKey]
    next_id: int
    base: int
    activated: frozenset[str]
    origin: dict[int, Origin]
    _out: Index | None
    _in: Index | None
    _bytype: dict[str, list[int]] | None
    _key: StateKey | None
    _touch: frozenset[LinkKey] | None
    _tkey: frozenset[tuple[int, str]] | None
    _delta: tuple[State, Set[LinkKey], Set[LinkKey]] | None
    _retyped: tuple[int, frozenset[int]] | None
    _ldiff: tuple[int, Set[LinkKey], Set[LinkKey]] | None
    _btfrom: tuple[dict[str, list[int]], dict[int, str], frozenset[int]] | None
    unmatched: tuple[object, frozenset[str]] | None
    _inv: int | None

    def __init__(self, types: dict[int, str], links: frozenset[LinkKey], next_id: int, base: int,
                 activated: frozenset[str] = frozenset(), origin: dict[int, Origin] | None = None):
        self.types = types          # never mutated once built
        self.links = links
        self.next_id = next_id      # id the next created symbol gets
        self.base = base            # ids >= base were created during this search
        self.activated = activated  # dormant rules switched on by ``activates``
        # For symbols created during search: (rule, node, ids of the LHS symbols
        # it was linked to).  Only the heuristic reads it; it is not identity.
        self.origin = origin if origin is not None else _NO_ORIGIN
        # Caches, filled on first use or carried over by ``derive``.
        self._out = None
        self._in = None
        self._bytype = None
        self._key = None
        # The links with an end among the created symbols (ids >= base), when
        # known; ``derive`` maintains it incrementally.
        self._touch = None
        self._tkey = None  # frozenset(types.items()), cached
        self._delta = None  # (parent, added links, removed links): build indexes from the parent's
        self._retyped = None  # (id of the parent, the symbols whose type differs from the parent's)
        self._ldiff = None  # (id of the parent, links added, links removed), as the step said
        self._btfrom = None  # (the parent's type index, its types, the symbols retyped): patch on first use
        self.unmatched = None  # (an engine, its rules that have no match here): ``Engine.moves``
        self._inv = None  # ``invariant``'s sum, cached; ``derive`` updates it from the parent's

    @classmethod
    def from_model(cls, model: WorldModel, geometry: bool = False) -> State:
        m = model if geometry else without_geometry(model)
        types = dict(zip(m.symbols, map(attrgetter("type"), m.symbols.values())))   # (C speed)
        nid = max(model.symbols, default=0) + 1
        return cls(types, frozenset(m.links), nid, nid)

    # -- successors ---------------------------------------------------------
    def derive(self, types: dict[int, str], links: frozenset[LinkKey], next_id: int,
               activated: frozenset[str], origin: dict[int, Origin],
               retyped: frozenset[int] | None = None,
               link_changes: tuple[Set[LinkKey], Set[LinkKey]] | None = None) -> State:
        """The state a rule application makes from this one (same ``base``).

        ``types`` is this state's own dict when the application changed no
        type (then the type index and type key are shared), else a new dict;
        ``retyped``, when known, holds every symbol whose type it changed
        (created and deleted ones included), so that nothing compares the
        types whole; ``link_changes``, when known, is (links added, links
        removed), so that nothing compares the links whole either.
        What this state has computed is carried over cheaply: the links
        touching created symbols are updated from this state's, and its link
        indexes, when built, are patched on the new state's first use."""
        # Hot path (one call per generated state): every slot is set once here,
        # without going through __init__.
        nxt = _new(State)
        nxt.types = types
        nxt.links = links
        nxt.next_id = next_id
        nxt.base = base = self.base
        nxt.activated = activated
        nxt.origin = origin if origin is not None else _NO_ORIGIN
        nxt._key = None
        nxt.unmatched = None
        plinks = self.links
        ptouch = self._touch
        if ptouch is None and (not plinks or max(self.types, default=base) < base):  # (none created: none touches)
            ptouch = self._touch = _EMPTY
        touch: frozenset[LinkKey] | None = None
        delta: tuple[State, Set[LinkKey], Set[LinkKey]] | None = None
        if link_changes is not None:
            nxt._ldiff = (id(self), *link_changes)
        else:
            nxt._ldiff = None
        if ptouch is not None or self._out is not None:
            added = links - plinks if link_changes is None else link_changes[0]
            if ptouch is not None:
                new = frozenset(k for k in added if k[0] >= base or k[1] >= base)
                touch = (ptouch & links) | new if ptouch else new
            if self._out is not None:
                delta = (self, added, plinks - links if link_changes is None else link_changes[1])
        nxt._touch = touch
        nxt._delta = delta
        nxt._out = nxt._in = None
        if types is self.types:
            nxt._bytype = self._bytype
            nxt._btfrom = self._btfrom
            nxt._tkey = self._tkey
            nxt._retyped = None
        else:
            nxt._bytype = nxt._tkey = None
            nxt._retyped = None if retyped is None else (id(self), retyped)
            pbt = self._bytype
            nxt._btfrom = None if pbt is None or retyped is None else (pbt, self.types, retyped)
            ptkey = self._tkey
            if ptkey is not None and retyped is not None:   # the type key from the parent's: no tuple per symbol
                pt = self.types
                nxt._tkey = ptkey.difference([(i, pt[i]) for i in retyped if i in pt]).union(
                    [(i, types[i]) for i in retyped if i in types])
        inv = self._inv
        if inv is not None:    # the parent's sum, less what the step removed, plus what it added
            pt = self.types
            if types is not pt:
                changed = retyped if retyped is not None else {i for i, _ in types.items() ^ pt.items()}
                for i in changed:
                    if i in pt:
                        inv -= hash((i if i < base else -1, pt[i]))
                    if i in types:
                        inv += hash((i if i < base else -1, types[i]))
            if link_changes is not None:
                added, removed = link_changes
            else:
                added, removed = links - plinks, plinks - links
            for a, b, lb in added:
                inv += hash((a if a < base else -1, b if b < base else -1, lb))
            for a, b, lb in removed:
                inv -= hash((a if a < base else -1, b if b < base else -1, lb))
        nxt._inv = inv
        return nxt

    def type_changes(self, parent: State) -> frozenset[int]:
        """The symbols whose type may differ from ``parent``'s (created and deleted
        ones included): as the step that derived this state from ``parent`` said,
        or else by comparing the types whole."""
        if self.types is parent.types:
            return frozenset()
        r = self._retyped
        if r is not None and r[0] == id(parent):
            return r[1]
        return frozenset(i for i, _ in self.types.items() ^ parent.types.items())

    def step_from(self, parent: State) -> tuple[Collection[int], Set[LinkKey], Set[LinkKey]] | None:
        """(symbols whose type may differ, links added, links removed) from ``parent``,
        as the step that derived this state from it recorded them; None when it did not."""
        d = self._ldiff
        if d is None or d[0] != id(parent):
            return None
        if self.types is parent.types:
            return (), d[1], d[2]
        r = self._retyped
        if r is None or r[0] != id(parent):
            return None
        return r[1], d[1], d[2]

    def link_changes(self, parent: State) -> tuple[Set[LinkKey], Set[LinkKey]]:
        """(links added, links removed) from ``parent``'s: as the step that derived
        this state from ``parent`` said, or else by comparing the links whole."""
        d = self._ldiff
        if d is not None and d[0] == id(parent):
            return d[1], d[2]
        return self.links - parent.links, parent.links - self.links

    def with_activated(self, names: Iterable[str]) -> State:
        """This state with the rules ``names`` activated too; the structure,
        and every cache of it, is shared."""
        nxt = State(self.types, self.links, self.next_id, self.base, self.activated | frozenset(names),
                    self.origin)
        nxt._out, nxt._in, nxt._delta = self._out, self._in, self._delta
        nxt._bytype, nxt._touch, nxt._tkey = self._bytype, self._touch, self._tkey
        nxt._btfrom = self._btfrom
        return nxt

    def structure(self) -> tuple[frozenset[tuple[int, str]], frozenset[LinkKey]]:
        """(types, links) as frozensets: identity with every id as it is (``key()``
        renames created symbols); the types part is cached and shared with
        successors that keep this state's types."""
        tall = self._tkey
        if tall is None:
            tall = self._tkey = frozenset(self.types.items())
        return tall, self.links

    def share_indexes(self, other: State) -> bool:
        """Take ``other``'s link and type indexes when it has the same structure
        (the verifier's previous result is usually the next current model):
        O(1) instead of rebuilding them.  Returns whether they were shared."""
        if other is self or (self.links is not other.links and self.links != other.links) or (
                self.types is not other.types and self.types != other.types):
            return False
        out, inc = other.out, other.inc      # built (or patched) on other, immutable from then on
        self._out, self._in, self._delta = out, inc, None
        self._bytype, self._tkey, self._btfrom = other._bytype, other._tkey, other._btfrom
        return True

    def to_model(self, version: int = 0) -> WorldModel:
        m = WorldModel(version)
        for i in sorted(self.types):
            m.add_symbol(i, self.types[i])
        for s, d, l in sorted(self.links):
            m.add_link(s, d, l)
        return m

    # -- indexes ------------------------------------------------------------
    @property
    def out(self) -> Index:
        out = self._out
        if out is None:
            out = self._build()[0]
        elif type(out) is LinkIndex and out.below is None:     # flattened by its reads: the dict itself
            out = self._out = out.top
        return out

    @property
    def inc(self) -> Index:
        inc = self._in
        if inc is None:
            inc = self._build()[1]
        elif type(inc) is LinkIndex and inc.below is None:
            inc = self._in = inc.top
        return inc

    def _build(self) -> tuple[Index, Index]:
        """Build both link indexes (from the parent's, when it has them) and return them."""
        delta, self._delta = self._delta, None
        if delta is not None:
            parent, added, removed = delta
            pout, pinc = parent._out, parent._in  # built together: both or neither is None
            if type(pout) is LinkIndex and pout.below is None:     # flattened by its reads: the dict itself
                pout = parent._out = pout.top
            if type(pinc) is LinkIndex and pinc.below is None:
                pinc = parent._in = pinc.top
            if pout is not None and pinc is not None:
                # The parent's indexes with what changed laid over them (their
                # sets are shared: a changed one is copied first).
                built: list[Index] = []
                sides: tuple[tuple[Index, Literal[0, 1], Literal[0, 1]], ...] = ((pout, 0, 1), (pinc, 1, 0))
                for index, a, b in sides:
                    top: dict[IndexKey, set[int]] = {}
                    for k in removed:
                        key = (k[a], k[2])
                        if key not in top:
                            top[key] = set(index.get(key, ()))
                        top[key].discard(k[b])
                    for k in added:
                        key = (k[a], k[2])
                        if key not in top:
                            top[key] = set(index.get(key, ()))
                        top[key].add(k[b])
                    if isinstance(index, dict) and len(index) < LAYER_FROM:   # small: a copy is cheaper to read
                        flat = dict(index)
                        for key, v in top.items():
                            if v:
                                flat[key] = v
                            else:
                                flat.pop(key, None)
                        built.append(flat)
                        continue
                    layered = LinkIndex(top, index)
                    built.append(layered.flat() if layered.depth > MAX_LAYERS else layered)
                self._out, self._in = built[0], built[1]
                return built[0], built[1]
        out: defaultdict[IndexKey, set[int]] = defaultdict(set)
        inc: defaultdict[IndexKey, set[int]] = defaultdict(set)
        for s, d, l in self.links:
            out[(s, l)].add(d)
            inc[(d, l)].add(s)
        self._out, self._in = out, inc     # (get on a defaultdict adds no key)
        return self._out, self._in

    @property
    def by_type(self) -> dict[str, list[int]]:
        """Symbol ids by exact type (read with ``.get``); patched from the parent's
        where a step retyped, created or deleted a few symbols."""
        bt = self._bytype
        if bt is None:
            src = self._btfrom
            if src is not None:
                self._btfrom = None
                pbt, ptypes, retyped = src
                bt = dict(pbt)
                types = self.types
                for i in retyped:
                    old, new = ptypes.get(i), types.get(i)
                    if old == new:
                        continue
                    if old is not None:
                        bt[old] = [x for x in bt[old] if x != i]
                    if new is not None:
                        bt[new] = [*bt.get(new, ()), i]
            else:
                bt = defaultdict(list)
                for i, t in self.types.items():
                    bt[t].append(i)
            self._bytype = bt
        return bt

    @property
    def touching_created(self) -> frozenset[LinkKey]:
        """The links with at least one end created during search (id >= base)."""
        t = self._touch
        if t is None:
            base = self.base
            t = self._touch = _EMPTY if not self.types or max(self.types) < base else frozenset(
                k for k in self.links if k[0] >= base or k[1] >= base)
        return t

    # -- identity -----------------------------------------------------------
    def invariant(self) -> tuple[int, frozenset[str]]:
        """A number that renaming created symbols does not change (a sum of hashes of
        each symbol and link, a created end standing as -1), with the activated rules:
        states with equal keys have equal invariants.  From the parent's in O(change)."""
        inv = self._inv
        if inv is None:
            base, types = self.base, self.types
            if not types or max(types) < base:      # (nothing created, as in a start: C speed)
                inv = sum(map(hash, types.items())) + sum(map(hash, self.links))
            else:
                inv = sum(hash((i if i < base else -1, t)) for i, t in types.items())
                inv += sum(hash((a if a < base else -1, b if b < base else -1, lb)) for a, b, lb in self.links)
            self._inv = inv
        return inv, self.activated

    def key(self) -> StateKey:
        k = self._key
        if k is None:
            k = self._key = _canonical_key(self)
        return k

    def __repr__(self) -> str:
        return f"State({len(self.types)} symbols, {len(self.links)} links)"


class _Seen:
    """One state class of ``StateIds``: its number, and what identifies it: the first
    state's structure until a second state shares its invariant, then its key."""
    __slots__ = ("number", "structure", "key")

    def __init__(self, number: int, st: State):
        self.number = number
        # (a copy without the state's indexes, which stay free to go; with what its key is made from)
        bare = State(st.types, st.links, st.next_id, st.base, st.activated)
        bare._touch, bare._tkey = st._touch, st._tkey
        self.structure: State | None = bare
        self.key: StateKey | None = None

    def the_key(self) -> StateKey:
        if self.key is None:
            assert self.structure is not None
            self.key, self.structure = self.structure.key(), None
        return self.key


class StateIds:
    """Numbers states up to renaming of created symbols, as ``State.key`` tells them
    apart, computing keys only where two states share an invariant: a search whose
    states all differ (most do) computes none."""

    def __init__(self) -> None:
        self._classes: dict[tuple[int, frozenset[str]], list[_Seen]] = {}
        self._count = 0

    def __call__(self, st: State) -> int:
        inv = st.invariant()
        bucket = self._classes.get(inv)
        if bucket is None:
            self._count += 1
            self._classes[inv] = [_Seen(self._count, st)]
            return self._count
        k = st.key()
        for seen in bucket:
            if seen.the_key() == k:
                return seen.number
        self._count += 1
        new = _Seen(self._count, st)
        new.key, new.structure = k, None
        bucket.append(new)
        return self._count


def _canonical_key(st: State) -> StateKey:
    """(types, links among original symbols, links touching created symbols,
    activated), created symbols renamed canonically (-1, -2, ...).

    This is the whole state relabelled, split in parts: the links between
    original symbols are left as they are (and compared as one frozenset, at
    C speed); only types and links of created symbols are relabelled."""
    base = st.base
    types = st.types
    tall = st._tkey
    if tall is None:
        tall = st._tkey = frozenset(types.items())
    created = list(filter(base.__le__, types))     # (C speed)
    if not created:
        return (tall, st.links, _EMPTY, st.activated)
    touch = st.touching_created
    if len(created) == 1:
        rename = {created[0]: -1}
    else:
        # Colour refinement over created symbols: start from the type and the links
        # to original symbols, then fold in the colours of created neighbours.
        nbrs: dict[int, list[tuple[str, int, int]]] = {c: [] for c in created}
        fixed: dict[int, list[tuple[str, int, int]]] = {c: [] for c in created}
        for s, d, l in touch:            # (each has an end among the created symbols)
            if s >= base:
                if d >= base:
                    nbrs[s].append((l, 1, d))
                    nbrs[d].append((l, 0, s))
                else:
                    fixed[s].append((l, 1, d))
            else:
                fixed[d].append((l, 0, s))
        colour = {c: hash((types[c], tuple(sorted(fixed[c])))) for c in created}
        n_colours = len(set(colour.values()))
        while n_colours < len(created):
            # Only symbols not yet told apart are refined (and only those with created
            # neighbours): which they are depends on the state alone, so the key stays
            # canonical; once all are apart, no further round changes the order.
            count = Counter(colour.values())
            live = [c for c in created if nbrs[c] and count[colour[c]] > 1]
            if not live:
                break
            new = colour.copy()
            for c in live:
                new[c] = hash((colour[c], tuple(sorted([(l, o, colour[n]) for l, o, n in nbrs[c]]))))
            k = len(set(new.values()))
            colour = new
            if k == n_colours:
                break
            n_colours = k
        order = sorted(zip(map(colour.__getitem__, created), created))
        rename = {c: -1 - i for i, (_, c) in enumerate(order)}
    r = rename.get
    typed = list(map(types.__getitem__, created))
    tkey = tall.difference(zip(created, typed)).union(zip(map(rename.__getitem__, created), typed))
    rel = frozenset([(r(s, s), r(d, d), l) for s, d, l in touch])
    return (tkey, st.links - touch, rel, st.activated)
