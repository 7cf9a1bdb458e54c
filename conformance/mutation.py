"""Mutation analysis of the reference implementation: how many realistic
bugs the conformance suite catches (``v2v conformance mutate``).

The mutants are made by cosmic-ray's operators (its parso-based AST layer,
:func:`cosmic_ray.mutating.mutate_code`): a comparison at or across its
boundary (``<`` and ``<=``), a number off by one, ``+`` and ``-``, ``and`` and
``or``, a condition negated, ``True`` and ``False``, a loop run zero times, a
``break`` that continues.  cosmic-ray only rewrites source text here; running
the suite is ours, in this process:

1. The catalog is built, and so every expected answer is fixed, before any
   code is mutated (:func:`conformance.cases.catalog`).
2. A baseline run of every case through an in-process IUT records which
   lines of the mutated files each case executes (``sys.settrace``), so a
   mutant runs only the cases that reach its line (all of them for a line
   that runs at import time), quickest first, and stops at the first case
   it fails.
3. A mutant is a *shadow* copy of the modules: the mutated module, and every
   module in scope that imports it (directly or not), executed afresh from
   source into new module objects.  The IUT (:class:`MutantIut`) runs each
   request with those shadows in ``sys.modules`` and the real modules back
   in place the moment it answers, so the runner, the transmit-side checks
   and their reference receiver -- the oracle -- never run mutated code.

A mutant is *killed* when a case is FAIL, ERROR or INCONCLUSIVE against it
(strict: a different reason code counts), *survived* otherwise, and
*equivalent* when the checked-in file :data:`EQUIVALENTS_FILE` says why no
case can tell it from the reference.  The score is killed / (mutants -
equivalent).
"""

from __future__ import annotations

import ast
import contextlib
import dataclasses
import fnmatch
import hashlib
import io
import random
import re
import signal
import sys
import time
import tomllib
import types
from collections import defaultdict
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from .adapter import IutTimeout, LocalIut
from .model import Case, Verdict

__all__ = [
    "EQUIVALENTS_FILE",
    "OPERATORS",
    "SCOPE",
    "Exclusion",
    "Mutant",
    "MutationReport",
    "ScopeError",
    "enumerate_mutants",
    "load_equivalents",
    "reaching",
    "run_mutation",
    "scope_problems",
]

#: The modules whose decision code is mutated, with what is left alone (see
#: :class:`Exclusion`: qualified names, globs, ``<module>`` for module and
#: class bodies, optionally ``| TEXT`` for one argument of a module-level
#: call): what the IUT never runs on a conformance request (certificate
#: issuing, PKI files, reprs, APIs of the tools), or what is not a decision.
#: An exclusion that leaves out nothing (a renamed function) is refused
#: (:class:`ScopeError`).  Each unreached one was checked with the baseline
#: trace of the whole catalog (``baseline``: no case's requests run a line of
#: it) or, for values computed at import, by counting their reads over the
#: catalog (none).  ``station/verdict.py`` (the event and verdict record
#: types) and ``station/__init__.py`` hold no decision and are not mutated.
SCOPE: dict[str, tuple[str, ...]] = {
    # station API that no adapter request reaches (the adapter protocol asks
    # for verdicts, expiries, tables and frames, not these): station_id (the
    # IUT's identity is its configured certificate), transaction (the
    # transactions query reads the whole table), and check_frame, which is
    # `v2v verify`'s and `v2v decode --trust`'s (the adapter's rx runs receive())
    "v2vproto.station.station": (
        "ReferenceStation.authoritative", "ReferenceStation.memory", "ReferenceStation.next_timer",
        "ReferenceStation.station_id", "ReferenceStation.transaction", "ReferenceStation.check_frame",
    ),  # fmt: skip
    # the defaults are not the IUT's to use: every configure request carries
    # every parameter [IUT-012] (the runner's, from the unmutated defaults);
    # what the IUT computes from them (__post_init__) is mutated, and
    # max_age_us is the trace tools' (the station reads max_age_ms)
    "v2vproto.station.config": ("<module>", "StationConfig.max_age_us"),
    "v2vproto.station.degrade": (),
    "v2vproto.station.lifecycle": (),
    "v2vproto.station.neighbors": ("usable", "NeighborEntry.age", "NeighborEntry.intent", "NeighborEntry.degraded", "NeighborTable.next_deadline"),
    "v2vproto.station.peek": ("rewrite_header",),
    "v2vproto.station.replay": (),
    "v2vproto.station.sequence": (),
    "v2vproto.station.transactions": ("TransactionInfo.authoritative",),
    # the ordered receive checks [RCV-020]: check_names/replace_check/
    # select_checks build the table (faulty IUTs, `v2v verify`), no request
    # reaches them with a decision to make; a check's step number (the third
    # argument of each Check in RECEIVE_CHECKS, the step of RCV-001 it belongs
    # to) is read by nothing but replace_check: the pipeline runs the table
    # in its tuple order
    "v2vproto.station.checks": ("check_names", "replace_check", "select_checks", '<module> | Check("*", "*", [0-9]*'),
    "v2vproto.station.hazard": (),
    # next_transmission (with _earliest_fit) and next_beacon say when the
    # scheduler next has work, for a radio loop around the reference; the
    # transmit action asks what goes on air at the request's time [IUT-017],
    # [CNG-030], so no request reaches them
    "v2vproto.station.scheduler": ("SendScheduler.next_beacon", "SendScheduler.next_transmission", "SendScheduler._earliest_fit"),
    # describe() is for `v2v decode`
    "v2vproto.security.envelope": ("*.describe",),
    # the strict canonical COER reader of envelopes and certificates [SEC-001]
    "v2vproto.security._coer": (),
    # issue_certificate and group_permissions (and their defaults) issue: the
    # IUT never does; describe() is for the tools; valid_at is the tools' (the
    # validity check compares the period itself [TRU-003]); the lazy key's
    # __getattr__ serves the key's other methods (public_bytes, ...), which
    # only the tools call; repr() of a Certificate or Credential is in no answer
    "v2vproto.security.certificates": (
        "issue_certificate", "group_permissions", "*.describe", "Certificate.valid_at", "LazyPublicKey.__getattr__",
        "<module> | *field(repr=False",
    ),  # fmt: skip
    # verify_frame and the station it builds (_verifier) are `v2v verify`'s
    # (the station authenticates in its own pipeline); from_pki_dir loads a
    # `v2v pki init` directory for the tools (the IUT's store is built from
    # the configure request); len() of the store no request reads; repr() of
    # a ChainResult is in no answer
    "v2vproto.security.trust": ("TrustStore.from_pki_dir", "TrustStore.verify_frame", "_verifier", "TrustStore.__len__", "<module> | *repr=False"),
    "v2vproto.security.ssp": ("make_ssp", "make_ssp_range"),
    # config_parameters builds the runner's configure requests, in the
    # runner, never the IUT's answer; the serving loops are around the IUT
    "conformance.iut": ("serve_stdio", "serve_tcp", "_serve", "ReferenceIut.op_hello", "config_parameters"),
}

#: Modules that may be shadowed (they import a mutated module, directly or
#: not); the closure of a mutated module is taken within these.
SHADOWABLE_PACKAGES = ("v2vproto.station", "v2vproto.security", "conformance.iut")

#: cosmic-ray operators used by default: the bugs a vendor ships (a boundary,
#: an off-by-one, a sign, a negation, a wrong connective, a skipped loop).
OPERATORS: tuple[str, ...] = (
    "core/ReplaceComparisonOperator_Lt_LtE",
    "core/ReplaceComparisonOperator_LtE_Lt",
    "core/ReplaceComparisonOperator_Gt_GtE",
    "core/ReplaceComparisonOperator_GtE_Gt",
    "core/ReplaceComparisonOperator_Eq_NotEq",
    "core/ReplaceComparisonOperator_NotEq_Eq",
    "core/ReplaceComparisonOperator_Is_IsNot",
    "core/ReplaceComparisonOperator_IsNot_Is",
    "core/ReplaceBinaryOperator_Add_Sub",
    "core/ReplaceBinaryOperator_Sub_Add",
    "core/ReplaceBinaryOperator_Mul_FloorDiv",
    "core/ReplaceBinaryOperator_FloorDiv_Mul",
    "core/ReplaceBinaryOperator_Mod_FloorDiv",
    "core/NumberReplacer",
    "core/AddNot",
    "core/ReplaceTrueWithFalse",
    "core/ReplaceFalseWithTrue",
    "core/ReplaceAndWithOr",
    "core/ReplaceOrWithAnd",
    "core/ReplaceBreakWithContinue",
    "core/ZeroIterationForLoop",
)

EQUIVALENTS_FILE = Path(__file__).with_name("mutation_equivalents.toml")

_RULE_RE = re.compile(r"\[([A-Z]{3}-\d{3})\]")
#: seconds a mutant's whole run may take before it counts as a hang (killed)
MUTANT_TIMEOUT = 20.0


class MutationToolMissing(RuntimeError):
    """cosmic-ray is not installed (``pip install 'v2vproto[mutation]'``)."""


def _cosmic_ray() -> Any:
    try:
        import cosmic_ray.mutating
        import cosmic_ray.plugins
    except ImportError:
        raise MutationToolMissing("mutation analysis needs cosmic-ray: pip install 'v2vproto[mutation]'") from None
    return cosmic_ray


# -- mutants -------------------------------------------------------------------------


@dataclass(frozen=True)
class Mutant:
    module: str
    path: str  # repository-relative, for reports
    operator: str
    occurrence: int
    #: which of this operator's positions on lines of this text in this
    #: function (0 for the first)
    nth: int
    line: int
    end_line: int
    column: int
    function: str  # enclosing qualified name, "<module>" at module level
    original: str  # the source line, stripped
    rules: tuple[str, ...]
    #: whether the mutated code runs at import time (a module-level statement,
    #: a class body, a default, a decorator): every case then reaches it
    import_time: bool

    @property
    def key(self) -> tuple[str, str, str, str, int]:
        """What identifies a mutant across unrelated edits of its file."""
        return (self.path, self.function, self.operator, self.original, self.nth)

    @property
    def ident(self) -> str:
        digest = hashlib.sha1("\x1f".join(map(str, self.key)).encode()).hexdigest()[:8]
        return f"{self.path}:{self.line}:{self.operator.split('/')[-1]}:{digest}"

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.ident,
            "file": self.path,
            "line": self.line,
            "function": self.function,
            "operator": self.operator,
            "column": self.column,
            "nth": self.nth,
            "original": self.original,
            "rules": list(self.rules),
        }


def _module_path(module: str) -> Path:
    mod = sys.modules.get(module)
    if mod is None:
        __import__(module)
        mod = sys.modules[module]
    path = Path(mod.__file__)  # type: ignore[arg-type]
    if path.suffix != ".py":
        # a compiled installation: a mutant of the .py would not change what runs
        raise RuntimeError(
            f"{module} runs compiled ({path.name}): mutation analysis needs the .py sources to run (set V2V_PURE=1)"
        )
    return path


def _display_path(path: Path) -> str:
    parts = path.parts
    for anchor in ("v2vproto", "conformance"):
        if anchor in parts:
            i = len(parts) - 1 - parts[::-1].index(anchor)
            return "/".join(parts[i:])
    return path.name


@dataclass
class _FunctionMap:
    """Line -> enclosing function, and which lines run only at import time."""

    spans: list[tuple[int, int, str, int]]  # (body start, end, qualname, def line)
    source_lines: list[str]

    @classmethod
    def build(cls, source: str) -> _FunctionMap:
        tree = ast.parse(source)
        spans: list[tuple[int, int, str, int]] = []

        def walk(node: ast.AST, prefix: str) -> None:
            for child in ast.iter_child_nodes(node):
                if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    name = f"{prefix}{child.name}"
                    body_start = child.body[0].lineno
                    spans.append((body_start, child.end_lineno or body_start, name, child.lineno))
                    walk(child, name + ".")
                elif isinstance(child, ast.ClassDef):
                    walk(child, f"{prefix}{child.name}.")
                else:
                    walk(child, prefix)

        walk(tree, "")
        return cls(spans, source.splitlines())

    def function_at(self, line: int) -> tuple[str, bool]:
        """(innermost function whose body holds ``line``, whether the line runs
        at import time)."""
        best: tuple[int, int, str, int] | None = None
        for span in self.spans:
            if span[0] <= line <= span[1] and (best is None or span[0] >= best[0]):
                best = span
        if best is None:
            return "<module>", True
        return best[2], False

    def signature_of(self, line: int) -> str | None:
        """The innermost function whose signature (``def`` line to the line
        before its body: the parameters' defaults) holds ``line``, if any."""
        best: tuple[int, int, str, int] | None = None
        for span in self.spans:
            if span[3] <= line < span[0] and (best is None or span[3] >= best[3]):
                best = span
        return None if best is None else best[2]

    def names(self) -> set[str]:
        """Every function's qualified name, and ``<module>``."""
        return {span[2] for span in self.spans} | {"<module>"}

    def function_text(self, name: str) -> str:
        for start, end, qual, def_line in self.spans:
            if qual == name:
                return "\n".join(self.source_lines[def_line - 1 : end])
        return ""


def _docstring_lines(source: str) -> set[int]:
    lines: set[int] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
                lines.update(range(first.lineno, (first.end_lineno or first.lineno) + 1))
    return lines


def _string_spans(source: str) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """(start, end) positions of every f-string and string constant: text in a
    message (a verdict's detail) is not a decision."""
    spans = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.JoinedStr) or (isinstance(node, ast.Constant) and isinstance(node.value, str)):
            spans.append(((node.lineno, node.col_offset), (node.end_lineno or node.lineno, node.end_col_offset or 0)))
    return spans


def _in_spans(pos: tuple[int, int], spans: list[tuple[tuple[int, int], tuple[int, int]]]) -> bool:
    return any(a <= pos < b for a, b in spans)


def _product_spans(source: str) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """Where the ``*`` of each multiplication can be: between the operands of
    a ``BinOp`` (or ``AugAssign``) whose operator is ``Mult``.  parso calls
    every ``*`` an operator, so cosmic-ray would also make a keyword-only
    marker, ``*args`` or an unpacking ``//``: source that does not compile,
    no bug anyone ships."""
    spans = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Mult):
            left, right = node.left, node.right
            spans.append(((left.end_lineno or left.lineno, left.end_col_offset or 0), (right.lineno, right.col_offset)))
        elif isinstance(node, ast.AugAssign) and isinstance(node.op, ast.Mult):
            spans.append(((node.target.end_lineno or node.lineno, node.target.end_col_offset or 0), (node.value.lineno, node.value.col_offset)))
    return spans


def _annotation_and_all_lines(source: str) -> set[int]:
    """Lines of ``__all__`` and of annotations (no behaviour to mutate)."""
    lines: set[int] = set()
    for node in ast.walk(ast.parse(source)):
        targets: list[ast.AST] = []
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, ast.AnnAssign) and node.value is None:
            lines.update(range(node.lineno, (node.end_lineno or node.lineno) + 1))
        if any(isinstance(t, ast.Name) and t.id == "__all__" for t in targets):
            lines.update(range(node.lineno, (node.end_lineno or node.lineno) + 1))
    return lines


def _positions(source: str, operators: dict[str, Any]) -> dict[str, list[tuple[tuple[int, int], tuple[int, int]]]]:
    """Every position each operator can mutate in ``source``, in the order of
    cosmic-ray's occurrences (a pre-order walk of the parso tree, as
    :class:`cosmic_ray.mutating.MutationVisitor` counts them)."""
    _cosmic_ray()
    from cosmic_ray.ast import ast_nodes, get_ast

    out: dict[str, list[tuple[tuple[int, int], tuple[int, int]]]] = {name: [] for name in operators}
    for node in ast_nodes(get_ast(source)):
        for name, op in operators.items():
            out[name].extend(op.mutation_positions(node))
    return out


def _mutated_source(source: str, operator_name: str, occurrence: int) -> str | None:
    cr = _cosmic_ray()
    op = cr.plugins.get_operator(operator_name)()
    return cr.mutating.mutate_code(source, op, occurrence)  # type: ignore[no-any-return]


@cache
def _source(module: str) -> str:
    return _module_path(module).read_text(encoding="utf-8")


@cache
def _statement_starts(module: str) -> dict[int, int]:
    """Line -> first line of the innermost statement whose own text (for a
    compound statement, its header) holds it.  A case that runs a statement
    runs one of its lines up to a mutant's, but not always the mutant's own:
    ``a or b`` split over two lines skips the second when ``a`` is true."""
    spans = []
    for node in ast.walk(ast.parse(_source(module))):
        if not isinstance(node, ast.stmt):
            continue
        body = getattr(node, "body", None)
        end = body[0].lineno - 1 if isinstance(body, list) and body and isinstance(body[0], ast.stmt) else node.end_lineno or node.lineno
        spans.append((max(end, node.lineno) - node.lineno, node.lineno, max(end, node.lineno)))
    starts: dict[int, int] = {}
    for _, start, end in sorted(spans, reverse=True):  # the innermost (shortest) last
        for line in range(start, end + 1):
            starts[line] = start
    return starts


class ScopeError(ValueError):
    """A :data:`SCOPE` exclusion that leaves out nothing: it names no function
    of its module (a renamed or deleted one), or its text matches no mutant."""


@dataclass(frozen=True)
class Exclusion:
    """One :data:`SCOPE` exclusion.  ``"GLOB"`` leaves out every mutant in a
    function whose qualified name matches, and in that function's signature
    (its parameters' defaults, which only a call uses).  ``"GLOB | TEXT"``
    leaves out only the mutants there whose line, up to the end of the
    mutated text and stripped, matches the glob ``TEXT``: one argument of a
    module-level call (``Check(..., 5, ...)``, ``field(repr=False)``)."""

    function: str
    text: str | None = None

    @classmethod
    def parse(cls, raw: str) -> Exclusion:
        function, sep, text = raw.partition(" | ")
        return cls(function.strip(), text.strip() if sep else None)

    def __str__(self) -> str:
        return self.function if self.text is None else f"{self.function} | {self.text}"

    def names_function_of(self, fmap: _FunctionMap) -> bool:
        return any(fnmatch.fnmatchcase(name, self.function) for name in fmap.names())

    def matches(self, owners: Sequence[str], upto: str) -> bool:
        return any(fnmatch.fnmatchcase(o, self.function) for o in owners) and (self.text is None or fnmatch.fnmatchcase(upto, self.text))


def _exclusions(module: str) -> tuple[Exclusion, ...]:
    return tuple(Exclusion.parse(raw) for raw in SCOPE.get(module, ()))


def scope_problems(modules: Sequence[str] | None = None, operators: Sequence[str] = OPERATORS) -> list[str]:
    """Every :data:`SCOPE` exclusion of ``modules`` (default: all) that leaves
    out nothing, as a sentence each (empty when every one is live)."""
    problems: list[str] = []
    enumerate_mutants(modules, operators, problems=problems)
    return problems


def enumerate_mutants(
    modules: Sequence[str] | None = None,
    operators: Sequence[str] = OPERATORS,
    *,
    problems: list[str] | None = None,
    exclude: bool = True,
) -> list[Mutant]:
    """Every mutant of ``modules`` (default: :data:`SCOPE`) by ``operators``,
    in a stable order (by file, then operator, then occurrence), without
    those :data:`SCOPE` leaves out (all of them with ``exclude=False``).  A
    :data:`SCOPE` exclusion that leaves out nothing is a :class:`ScopeError`
    (or, with ``problems`` given, appended to it)."""
    cr = _cosmic_ray()
    ops = {name: cr.plugins.get_operator(name)() for name in operators}
    out: list[Mutant] = []
    dead: list[str] = []
    for module in modules or SCOPE:
        excluded = _exclusions(module) if exclude else ()
        used: set[Exclusion] = set()
        source = _source(module)
        path = _display_path(_module_path(module))
        fmap = _FunctionMap.build(source)
        skip = _docstring_lines(source) | _annotation_and_all_lines(source)
        lines = source.splitlines()
        strings = _string_spans(source)
        products = _product_spans(source)
        for name, positions in _positions(source, ops).items():
            # nth counts the operator's positions on lines of the same text in
            # the same function: stable under unrelated edits, unique per mutant
            on_line: dict[tuple[str, str], int] = defaultdict(int)
            for occ, (start, end) in enumerate(positions):
                line = start[0]
                text = lines[line - 1]
                slot = (_FunctionMap.function_at(fmap, line)[0], text.strip())
                nth = on_line[slot]
                on_line[slot] += 1
                if line in skip or "pragma: no mutate" in text or text.lstrip().startswith(("#", "@")):
                    continue  # a decorator's arguments (dataclass slots, frozen) are no decision
                # parso columns count characters, ast's UTF-8 octets: equal on ASCII lines
                if _in_spans((start[0], start[1]), strings):
                    continue
                if name == "core/ReplaceBinaryOperator_Mul_FloorDiv" and not _in_spans((start[0], start[1]), products):
                    continue  # a * that is no multiplication: its mutant would not compile
                function, import_time = fmap.function_at(line)
                owners = (function, fmap.signature_of(line) or function)
                upto = (text[: end[1]] if end[0] == line else text).strip()
                hit = next((x for x in excluded if x.matches(owners, upto)), None)
                if hit is not None:
                    used.add(hit)
                    continue
                rules = tuple(dict.fromkeys(_RULE_RE.findall(text))) or tuple(dict.fromkeys(_RULE_RE.findall(fmap.function_text(function))))
                out.append(Mutant(module, path, name, occ, nth, line, end[0], start[1], function, text.strip(), rules, import_time))
        for x in excluded:
            if not x.names_function_of(fmap):
                dead.append(f"SCOPE[{module!r}]: the exclusion {str(x)!r} names no function of {path}")
            elif x.text is not None and x not in used and tuple(operators) == OPERATORS:
                dead.append(f"SCOPE[{module!r}]: the exclusion {str(x)!r} matches no mutant of {path}")
    if problems is not None:
        problems.extend(dead)
    elif dead:
        raise ScopeError("; ".join(dead))
    return out


def mutated_line(mutant: Mutant, source: str | None = None) -> str:
    """The mutant's version of its line (stripped), for reports."""
    if source is None:
        source = _mutated_source(_source(mutant.module), mutant.operator, mutant.occurrence)
    if source is None:
        return ""
    old, new = _source(mutant.module).splitlines(), source.splitlines()
    for o, n in zip(old[mutant.line - 1 :], new[mutant.line - 1 :]):
        if o != n:
            return n.strip()
    return new[mutant.line - 1].strip() if mutant.line - 1 < len(new) else ""


# -- equivalents -----------------------------------------------------------------------


@dataclass(frozen=True)
class Equivalent:
    file: str
    function: str
    operator: str
    original: str
    nth: int
    mutated: str
    reason: str

    @property
    def key(self) -> tuple[str, str, str, str, int]:
        return (self.file, self.function, self.operator, self.original, self.nth)


def load_equivalents(path: Path = EQUIVALENTS_FILE) -> dict[tuple[str, str, str, str, int], Equivalent]:
    """The checked-in equivalent mutants, by key.  Every entry needs a reason.

    An entry names one mutant exactly, or (``pattern = true``) every mutant
    whose function, operator and original line match its globs (``nth``
    left out: any position on the line); a pattern's key has ``nth`` -1."""
    if not path.exists():
        return {}
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    out = {}
    for i, entry in enumerate(data.get("equivalent", [])):
        pattern = bool(entry.get("pattern", False))
        need = ("file", "function", "operator", "original", "reason") + (() if pattern else ("mutated",))
        missing = [k for k in need if not str(entry.get(k, "")).strip()]
        if missing:
            raise ValueError(f"{path.name}: equivalent[{i}]: missing {', '.join(missing)}")
        nth = -1 if pattern else int(entry.get("nth", 0))
        eq = Equivalent(entry["file"], entry["function"], entry["operator"], entry["original"], nth, entry.get("mutated", ""), entry["reason"])
        out[eq.key] = eq
    return out


def _matches(eq: Equivalent, m: Mutant) -> bool:
    if eq.nth >= 0:
        return eq.key == m.key
    return (
        eq.file == m.path
        and fnmatch.fnmatchcase(m.function, eq.function)
        and fnmatch.fnmatchcase(m.operator, eq.operator)
        and fnmatch.fnmatchcase(m.original, eq.original)
    )


def equivalent_for(m: Mutant, equivalents: dict[tuple[str, str, str, str, int], Equivalent]) -> Equivalent | None:
    exact = equivalents.get(m.key)
    if exact is not None:
        return exact
    return next((e for e in equivalents.values() if e.nth < 0 and _matches(e, m)), None)


# -- shadow modules --------------------------------------------------------------------


def _in_shadow_scope(name: str) -> bool:
    return any(name == p or name.startswith(p + ".") for p in SHADOWABLE_PACKAGES)


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> list[str]:
    if node.level:
        base = module if is_package else module.rpartition(".")[0]
        for _ in range(node.level - 1):
            base = base.rpartition(".")[0]
        target = f"{base}.{node.module}" if node.module else base
    else:
        target = node.module or ""
    names = [target]
    names += [f"{target}.{a.name}" for a in node.names]  # ``from . import _oer``
    return names


@cache
def _imports(module: str) -> tuple[frozenset[str], frozenset[str]]:
    """(every in-scope module ``module`` imports anywhere, those imported at
    module level)."""
    mod = sys.modules[module]
    is_package = hasattr(mod, "__path__")
    tree = ast.parse(Path(mod.__file__).read_text(encoding="utf-8"))  # type: ignore[arg-type]
    every: set[str] = set()
    top: set[str] = set()
    toplevel = set(map(id, tree.body))
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.ImportFrom):
            names = _resolve(module, is_package, node)
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        names = [n for n in names if n in sys.modules and _in_shadow_scope(n) and n != module]
        every.update(names)
        if id(node) in toplevel:
            top.update(names)
    return frozenset(every), frozenset(top)


def _shadow_universe() -> list[str]:
    return sorted(n for n in list(sys.modules) if _in_shadow_scope(n) and getattr(sys.modules[n], "__file__", None))


def shadow_closure(module: str) -> list[str]:
    """``module`` and every shadowable module that imports it, directly or
    not, in an order where each comes after what it imports at module level."""
    universe = _shadow_universe()
    closure = {module}
    changed = True
    while changed:
        changed = False
        for m in universe:
            if m not in closure and _imports(m)[0] & closure:
                closure.add(m)
                changed = True
        # a package whose submodule is shadowed is shadowed too (its attributes)
        for m in list(closure):
            parent = m.rpartition(".")[0]
            if parent and parent in universe and parent not in closure:
                closure.add(parent)
                changed = True
    order: list[str] = []
    seen: set[str] = set()

    def visit(m: str) -> None:
        if m in seen:
            return
        seen.add(m)
        for dep in sorted(_imports(m)[1] & closure):
            visit(dep)
        order.append(m)

    for m in sorted(closure):
        visit(m)
    return order


@cache
def _compiled(module: str) -> types.CodeType:
    path = _module_path(module)
    return compile(path.read_text(encoding="utf-8"), str(path), "exec")


class Shadow:
    """Fresh copies of a set of modules, one of them from mutated source."""

    def __init__(self, module: str, source: str | None) -> None:
        self.names = shadow_closure(module)
        self.modules: dict[str, types.ModuleType] = {}
        for name in self.names:
            real = sys.modules[name]
            mod = types.ModuleType(name, real.__doc__)
            mod.__file__ = real.__file__
            mod.__package__ = real.__package__
            mod.__spec__ = real.__spec__
            if hasattr(real, "__path__"):
                mod.__path__ = list(real.__path__)  # type: ignore[attr-defined]
            self.modules[name] = mod
        self.real = {name: sys.modules[name] for name in self.names}
        code = {name: _compiled(name) for name in self.names}
        if source is not None:
            code[module] = compile(source, str(_module_path(module)), "exec")
        with self.installed():
            for name in self.names:
                exec(code[name], self.modules[name].__dict__)  # noqa: S102 - our own source, mutated
                parent, _, child = name.rpartition(".")
                if parent in self.modules:
                    setattr(self.modules[parent], child, self.modules[name])

    @contextlib.contextmanager
    def installed(self) -> Iterator[None]:
        saved = {name: sys.modules.get(name) for name in self.names}
        sys.modules.update(self.modules)
        try:
            yield
        finally:
            for name, mod in saved.items():
                if mod is None:
                    sys.modules.pop(name, None)
                else:
                    sys.modules[name] = mod


class _Hang(BaseException):
    """A mutant ran past its time (raised by the interval timer)."""


class MutantIut(LocalIut):
    """An in-process IUT that runs each request inside a :class:`Shadow`: the
    mutated code runs here and nowhere else."""

    def __init__(self, shadow: Shadow | None, request_timeout: float = 5.0, tracer: Callable[..., Any] | None = None) -> None:
        iut_module = shadow.modules.get("conformance.iut") if shadow else None
        if iut_module is None:
            import conformance.iut as iut_module
        self.shadow = shadow
        self.tracer = tracer
        super().__init__(iut_module.ReferenceIut, request_timeout)
        self.description = "mutant"

    def _open(self) -> None:
        with self._installed():
            super()._open()

    @contextlib.contextmanager
    def _installed(self) -> Iterator[None]:
        ctx = self.shadow.installed() if self.shadow is not None else contextlib.nullcontext()
        with ctx, contextlib.redirect_stderr(io.StringIO()):
            if self.tracer is not None:
                sys.settrace(self.tracer)
            try:
                yield
            finally:
                if self.tracer is not None:
                    sys.settrace(None)

    def _send(self, data: bytes) -> None:
        try:
            with self._installed():
                super()._send(data)
        except _Hang:
            raise IutTimeout("the mutant ran past its time") from None
        except RecursionError:
            raise IutTimeout("the mutant recursed without end") from None


@contextlib.contextmanager
def _time_limit(seconds: float) -> Iterator[None]:
    """Interrupt the main thread with :class:`_Hang` after ``seconds``."""
    if seconds <= 0 or not hasattr(signal, "setitimer") or not _main_thread():
        yield
        return

    def on_alarm(signum: int, frame: Any) -> None:
        raise _Hang()

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


# -- running ---------------------------------------------------------------------------


def _run(cases: Sequence[Case], iut: MutantIut, stop_at_first: bool) -> tuple[str | None, str, list[float]]:
    """(the first case that fails, what it says, each case's seconds)."""
    from . import cases as catalog_mod
    from .runner import run_cases

    killed_by: str | None = None
    message = ""
    durations: list[float] = []
    for case in cases:
        run = run_cases([case], iut, configure=catalog_mod.configure_for, tx_checker=catalog_mod.tx_checker, strict=True)
        r = run.results[0]
        durations.append(r.duration)
        if r.verdict.bad:
            killed_by, message = case.id, f"{r.verdict.value}: {r.message}"
            if stop_at_first:
                break
    return killed_by, message, durations


def baseline(cases: Sequence[Case], modules: Sequence[str]) -> tuple[dict[str, dict[str, set[int]]], dict[str, float]]:
    """Run every case on the unmutated reference in process, recording the
    lines of ``modules``' files each executes; the reference must pass all."""
    files = {str(_module_path(m)): m for m in modules}
    hits: dict[str, dict[str, set[int]]] = {}
    durations: dict[str, float] = {}
    current: dict[str, set[int]] = {}

    def local(frame: Any, event: str, arg: Any) -> Any:
        if event == "line":
            current.setdefault(frame.f_code.co_filename, set()).add(frame.f_lineno)
        return local

    def tracer(frame: Any, event: str, arg: Any) -> Any:
        if frame.f_code.co_filename in files:
            return local
        return None

    for case in cases:
        current = {}
        iut = MutantIut(None, tracer=tracer)
        killed, message, secs = _run([case], iut, stop_at_first=True)
        if killed:
            raise RuntimeError(f"the unmutated reference fails {case.id}: {message}")
        hits[case.id] = {files[f]: lines for f, lines in current.items()}
        durations[case.id] = secs[0]
    return hits, durations


@dataclass
class MutantResult:
    mutant: Mutant
    status: str  # killed, survived, equivalent, error
    killed_by: str | None = None
    detail: str = ""
    cases_run: int = 0
    seconds: float = 0.0
    mutated: str = ""

    def to_json(self) -> dict[str, Any]:
        return {**self.mutant.to_json(), "mutated": self.mutated, "status": self.status, "killedBy": self.killed_by, "detail": self.detail, "casesRun": self.cases_run, "seconds": round(self.seconds, 3)}


@dataclass
class MutationReport:
    results: list[MutantResult] = field(default_factory=list)
    total_mutants: int = 0
    sampled: bool = False
    seconds: float = 0.0
    baseline_seconds: float = 0.0
    stale_equivalents: list[dict[str, str]] = field(default_factory=list)

    def counts(self, results: Sequence[MutantResult] | None = None) -> dict[str, Any]:
        rs = self.results if results is None else results
        c = {s: sum(1 for r in rs if r.status == s) for s in ("killed", "survived", "equivalent")}
        live = c["killed"] + c["survived"]
        return {"mutants": len(rs), **c, "score": round(c["killed"] / live, 4) if live else 1.0}

    @property
    def score(self) -> float:
        return float(self.counts()["score"])

    def by_file(self) -> dict[str, dict[str, Any]]:
        groups: dict[str, list[MutantResult]] = defaultdict(list)
        for r in self.results:
            groups[r.mutant.path].append(r)
        return {k: self.counts(v) for k, v in sorted(groups.items())}

    def by_rule(self) -> dict[str, dict[str, Any]]:
        groups: dict[str, list[MutantResult]] = defaultdict(list)
        for r in self.results:
            for rule in r.mutant.rules or ("(none cited)",):
                groups[rule].append(r)
        return {k: self.counts(v) for k, v in sorted(groups.items())}

    def to_json(self) -> dict[str, Any]:
        return {
            "tool": "cosmic-ray operators, in-process runner (conformance.mutation)",
            "summary": {**self.counts(), "totalMutants": self.total_mutants, "sampled": self.sampled, "seconds": round(self.seconds, 1), "baselineSeconds": round(self.baseline_seconds, 1)},
            "byFile": self.by_file(),
            "byRule": self.by_rule(),
            "survivors": [r.to_json() for r in self.results if r.status == "survived"],
            "staleEquivalents": self.stale_equivalents,
            "mutants": [r.to_json() for r in self.results],
        }


def run_mutation(
    *,
    modules: Sequence[str] | None = None,
    operators: Sequence[str] = OPERATORS,
    sample: int | None = None,
    seed: int = 0,
    case_patterns: Sequence[str] = (),
    equivalents_path: Path = EQUIVALENTS_FILE,
    mutant_timeout: float = MUTANT_TIMEOUT,
    on_result: Callable[[MutantResult, int, int], None] | None = None,
    only: Sequence[str] = (),
) -> MutationReport:
    """Mutate, run the suite against each mutant in process, and report."""
    from .cases import catalog
    from .runner import select_cases

    t0 = time.monotonic()
    # 1. every expected answer is fixed before any code is mutated
    cases = select_cases(catalog(), case_patterns)
    modules = list(modules or SCOPE)
    for m in modules:
        __import__(m)
    every = enumerate_mutants(modules, operators)
    mutants = every
    if only:
        mutants = [m for m in mutants if any(fnmatch.fnmatchcase(m.ident, p) or m.ident.startswith(p) for p in only)]
    total = len(mutants)
    equivalents = load_equivalents(equivalents_path)
    # an entry naming no mutant is stale: checked over the whole scope, or
    # (a --file run) over the entries of the files run
    full_scope = set(modules) == set(SCOPE)
    files = {_display_path(_module_path(m)) for m in modules}
    judged = tuple(operators) == OPERATORS and not only
    stale = [
        dataclasses.asdict(e)
        for e in equivalents.values()
        if judged and (full_scope or e.file in files) and not any(_matches(e, m) for m in every)
    ]
    if sample is not None and sample < len(mutants):
        mutants = sorted(random.Random(seed).sample(mutants, sample), key=lambda m: (m.path, m.line, m.operator, m.occurrence))
    # 2. which case reaches which line of the reference
    b0 = time.monotonic()
    hits, durations = baseline(cases, modules)
    baseline_seconds = time.monotonic() - b0
    by_speed = sorted(cases, key=lambda c: durations[c.id])
    report = MutationReport(total_mutants=total, sampled=sample is not None and sample < total, baseline_seconds=baseline_seconds, stale_equivalents=stale)
    for i, mutant in enumerate(mutants):
        m0 = time.monotonic()
        eq = equivalent_for(mutant, equivalents)
        if eq is not None:
            result = MutantResult(mutant, "equivalent", detail=eq.reason, mutated=eq.mutated)
        else:
            result = _run_mutant(mutant, by_speed, hits, mutant_timeout)
        result.seconds = time.monotonic() - m0
        report.results.append(result)
        if on_result is not None:
            on_result(result, i + 1, len(mutants))
    report.seconds = time.monotonic() - t0
    return report


def reaching(mutant: Mutant, cases: Sequence[Case], hits: dict[str, dict[str, set[int]]]) -> list[Case]:
    """The cases of ``cases`` that reach ``mutant`` on the reference, from the
    :func:`baseline` trace ``hits``: those that run its line (or an earlier
    line of its statement), every case for a line run at import."""
    if mutant.import_time:
        return list(cases)
    lines = set(range(mutant.line, mutant.end_line + 1))
    lines.update(range(_statement_starts(mutant.module).get(mutant.line, mutant.line), mutant.line))
    return [c for c in cases if hits[c.id].get(mutant.module, set()) & lines]


def _run_mutant(mutant: Mutant, by_speed: Sequence[Case], hits: dict[str, dict[str, set[int]]], timeout: float) -> MutantResult:
    original = _source(mutant.module)
    source = _mutated_source(original, mutant.operator, mutant.occurrence)
    if source is None:
        return MutantResult(mutant, "survived", detail="cosmic-ray made no mutation at this occurrence")
    new_line = mutated_line(mutant, source)
    reach = reaching(mutant, by_speed, hits)
    if not reach:
        # a function a module-level statement calls (a default config's
        # __post_init__) runs at import, before any case is traced: a mutant
        # that breaks the import is killed by every case all the same
        try:
            Shadow(mutant.module, source)
        except Exception as exc:
            return MutantResult(mutant, "killed", killed_by="(import)", detail=f"{type(exc).__name__}: {exc}", mutated=new_line)
        return MutantResult(mutant, "survived", detail="no case reaches this line", mutated=new_line)
    try:
        with _time_limit(timeout):
            shadow = Shadow(mutant.module, source)
            killed_by, message, secs = _run(reach, MutantIut(shadow), stop_at_first=True)
    except _Hang:
        return MutantResult(mutant, "killed", killed_by="(timeout)", detail=f"the run passed {timeout:g} s", cases_run=len(reach), mutated=new_line)
    except Exception as exc:  # the mutant does not even import: any case kills it
        return MutantResult(mutant, "killed", killed_by="(import)", detail=f"{type(exc).__name__}: {exc}", mutated=new_line)
    if killed_by:
        return MutantResult(mutant, "killed", killed_by=killed_by, detail=message, cases_run=len(secs), mutated=new_line)
    return MutantResult(mutant, "survived", detail=f"{len(reach)} case(s) reach the line, none fails", cases_run=len(reach), mutated=new_line)
