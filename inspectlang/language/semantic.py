"""Language rules beyond the grammar: names, break placement, recursion, well-formed values.

``validate(program)`` returns every violation at once (it never stops at the
first), so the parser and the embedded API report the same errors. Each error
carries the node's position when it has one; nodes built in Python without a
position are located by their path instead, e.g. ``body[2].then[0]``.
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import field

from inspectlang._dataclasses import dataclass
from inspectlang.errors import InspectError, SemanticError
from inspectlang.language.ast import (
    COMPARE_OPS, And, Break, Call, Compare, Const, Def, Execute, If, Node, Not, Or,
    Palindrome, Program, Repeat, Stmt,
)

GOAL_LABEL = re.compile(r"[A-Za-z0-9_]+")
IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
KEYWORDS = frozenset({
    "execute", "palindrome", "repeat", "if", "else", "break", "const", "def",
    "timer", "and", "or", "not",
})
MAX_DEPTH = 100  # blocks nested deeper than this are refused (and would exhaust the stack)
# The largest repeat count: a round a nanosecond would take 30 years to finish, so no real
# program is refused, and every count stays exact in a 64-bit integer.
MAX_COUNT = 10**18
# The largest number magnitude (const values, timer comparisons): the largest 64-bit float,
# so that every number, integer or not, compares with the clock and prints back exactly.
MAX_NUMBER = sys.float_info.max
_MAX_NUMBER_INT = int(MAX_NUMBER)
MAX_NUMBER_DIGITS = len(str(_MAX_NUMBER_INT))  # 309: a longer integer literal is too large


def is_number(value) -> bool:
    """An int or float that is a real number literal (bool is not a number here)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def is_finite_number(value) -> bool:
    """A number within +-MAX_NUMBER. Integers are compared exactly: ``math.isfinite``
    would convert them to float, which overflows past 10**308."""
    if not is_number(value):
        return False
    if isinstance(value, int):
        return -_MAX_NUMBER_INT <= value <= _MAX_NUMBER_INT
    return math.isfinite(value)


def is_count(value) -> bool:
    """A whole number a repeat may take: 1 to MAX_COUNT."""
    return isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= MAX_COUNT


@dataclass
class _Scope:
    """What the walk has learnt so far: definitions, uses, the call graph."""

    consts: dict[str, Const] = field(default_factory=dict)
    defs: dict[str, Def] = field(default_factory=dict)
    calls: dict[str, list[Call]] = field(default_factory=dict)  # procedure (or "") -> calls in it
    # (name, using node, its path, index of the top-level statement holding the use)
    const_uses: list[tuple[str, Node, str, int]] = field(default_factory=list)


class _Validator:
    def __init__(self):
        self.errors: list[InspectError] = []
        self.scope = _Scope()
        self.order: dict[int, int] = {}  # id(top-level stmt) -> its index, for "before use"
        self.deep_condition_reported = False

    # -- reporting ----------------------------------------------------------

    def error(self, node: Node | None, path: str, message: str, hint: str, label: str) -> None:
        """Record a SemanticError at ``node`` (naming ``path`` when it has no position)."""
        pos = getattr(node, "pos", None)
        if pos is None:
            message = f"{message} (at {path})"
        self.errors.append(SemanticError(
            message, line=pos.line if pos else None, column=pos.column if pos else None,
            hint=hint, label=label,
        ))

    # -- the walk -----------------------------------------------------------

    def program(self, program: Program) -> None:
        """Validate a whole program: its definitions, every statement, then the rules across
        statements (const order, calls, recursion)."""
        if not isinstance(program, Program):
            raise TypeError(f"expected a Program, not {type(program).__name__}")
        self.collect_definitions(program.body)
        self.current_proc = ""
        self.top_index = 0
        for index, stmt in enumerate(program.body):
            self.top_index = index
            self.current_proc = stmt.name if isinstance(stmt, Def) else ""
            self.stmt(stmt, f"body[{index}]", depth=0, in_repeat=False, top=True)
        self.check_const_order()
        self.check_calls()
        self.check_recursion()

    def collect_definitions(self, body: tuple[Stmt, ...]) -> None:
        """Record the top-level consts and defs; a name defined twice is an error."""
        for index, stmt in enumerate(body):
            if not isinstance(stmt, (Const, Def)):
                continue
            name = stmt.name
            first = self.scope.consts.get(name) or self.scope.defs.get(name)
            if first is not None:
                where = f"line {first.pos.line}" if first.pos else "earlier"
                self.error(stmt, f"body[{index}]", f"'{name}' is defined twice",
                           f"the first definition is at {where}; rename one of them", "duplicate-definition")
                continue
            if isinstance(stmt, Const):
                self.scope.consts[name] = stmt
                self.order[id(stmt)] = index
            else:
                self.scope.defs[name] = stmt

    def block(self, stmts, path: str, depth: int, in_repeat: bool) -> None:
        """Validate a block's statements (a block nested more than MAX_DEPTH deep is one error)."""
        if not isinstance(stmts, tuple):
            self.error(None, path, "a block must be a list of statements", "", "type")
            return
        if depth > MAX_DEPTH:
            first = stmts[0] if stmts else None
            self.error(first, path, f"blocks are nested more than {MAX_DEPTH} deep",
                       "split the program into procedures (def)", "depth")
            return
        for index, stmt in enumerate(stmts):
            self.stmt(stmt, f"{path}[{index}]", depth, in_repeat, top=False)

    def stmt(self, stmt, path: str, depth: int, in_repeat: bool, top: bool) -> None:
        """Validate one statement by its kind."""
        match stmt:
            case Execute(goal=goal):
                self.goal(stmt, path, goal)
            case Palindrome(goals=goals):
                if not goals:
                    self.error(stmt, path, "palindrome() needs at least one goal",
                               "write palindrome(G1, ..., Gk) with k >= 1, e.g. palindrome(1, 2)",
                               "empty-palindrome")
                for goal in goals:
                    self.goal(stmt, path, goal)
            case Repeat(count=count, body=body):
                self.count(stmt, path, count)
                self.block(body, f"{path}.body", depth + 1, in_repeat=True)
            case If(cond=cond, then=then, orelse=orelse):
                self.cond(cond, f"{path}.cond")
                self.block(then, f"{path}.then", depth + 1, in_repeat)
                if orelse is not None:
                    self.block(orelse, f"{path}.orelse", depth + 1, in_repeat)
            case Break():
                if not in_repeat:
                    self.error(stmt, path, "'break' outside a repeat",
                               "break leaves the innermost repeat { ... }; move it inside one",
                               "break-outside-repeat")
            case Const(name=name, value=value):
                if not top:
                    self.nested_definition(stmt, path, "const")
                self.name(stmt, path, name, "const")
                if not is_finite_number(value):
                    self.error(stmt, path,
                               f"const {name} must be a finite number, not {_shown(value)}",
                               f"write const NAME = NUMBER within +-{MAX_NUMBER:.6g}, "
                               "e.g. const TIME_LIMIT = 500", "value")
            case Def(name=name, body=body):
                if not top:
                    self.nested_definition(stmt, path, "def")
                self.name(stmt, path, name, "procedure")
                self.block(body, f"{path}.body", depth + 1, in_repeat=False)
            case Call(name=name):
                self.name(stmt, path, name, "procedure")
                self.scope.calls.setdefault(self.current_proc, []).append((stmt, path))
            case _:
                self.error(None, path, f"{type(stmt).__name__} is not a statement",
                           "use Execute, Palindrome, Repeat, If, Break, Const, Def or Call", "type")

    def nested_definition(self, stmt: Stmt, path: str, keyword: str) -> None:
        """Report a const or def inside a block."""
        self.error(stmt, path, f"'{keyword}' inside a block",
                   f"{keyword} is allowed at the top level only; move it out of the block",
                   f"{keyword}-inside-block")

    def goal(self, stmt: Stmt, path: str, goal) -> None:
        """Report a goal that is not a label."""
        if not isinstance(goal, str) or not GOAL_LABEL.fullmatch(goal):
            self.error(stmt, path, f"{goal!r} is not a goal label",
                       "goal labels are letters, digits and _, e.g. 1, 1W, dock", "label")

    def name(self, stmt: Stmt, path: str, name, what: str) -> None:
        """Report a const or procedure name that is not an identifier or is a keyword."""
        if not isinstance(name, str) or not IDENTIFIER.fullmatch(name) or name in KEYWORDS:
            self.error(stmt, path, f"{name!r} is not a valid {what} name",
                       "names start with a letter or _, then letters, digits, _; "
                       "keywords are reserved", "name")

    def count(self, stmt: Repeat, path: str, count) -> None:
        """Report a repeat count that is not a whole number from 1 to 10^18 (or a const holding
        one)."""
        if isinstance(count, str):
            self.use_const(count, stmt, path, integer=True)
        elif not is_count(count):
            self.error(stmt, path, _count_problem(count),
                       "write repeat N { ... } with 1 <= N <= 10^18, or a const holding one",
                       "bad-count")

    def cond(self, cond, path: str, depth: int = 0) -> None:
        """Validate a condition: its operators, numbers and consts, nested at most MAX_DEPTH deep."""
        if depth > MAX_DEPTH:
            if not self.deep_condition_reported:  # once, not at every branch beyond the cut
                self.error(cond, path, f"conditions are nested more than {MAX_DEPTH} deep",
                           "simplify the condition", "depth")
                self.deep_condition_reported = True
            return
        match cond:
            case Compare(op=op, value=value):
                if op not in COMPARE_OPS:
                    self.error(cond, path, f"unknown operator {op!r}",
                               "compare timer() with one of < <= > >=", "unknown-operator")
                if isinstance(value, str):
                    self.use_const(value, cond, path, integer=False)
                elif not is_finite_number(value):
                    self.error(cond, path,
                               f"timer() is compared with {_shown(value)}, not a finite number",
                               f"compare with a number within +-{MAX_NUMBER:.6g}, or a const",
                               "value")
            case And(left=left, right=right) | Or(left=left, right=right):
                self.cond(left, f"{path}.left", depth + 1)
                self.cond(right, f"{path}.right", depth + 1)
            case Not(operand=operand):
                self.cond(operand, f"{path}.operand", depth + 1)
            case _:
                self.error(None, path, f"{type(cond).__name__} is not a condition",
                           "use Compare, And, Or or Not", "type")

    def use_const(self, name: str, node: Node, path: str, integer: bool) -> None:
        """Note a use of const ``name``; report it when undefined, or when ``integer`` and its value
        is not a count."""
        const = self.scope.consts.get(name)
        if const is None:
            hint = ("define it at the top with const NAME = NUMBER"
                    if name not in self.scope.defs else f"'{name}' is a procedure, not a const")
            self.error(node, path, f"undefined const '{name}'", hint, "undefined-const")
            return
        self.scope.const_uses.append((name, node, path, self.top_index))
        if integer and not is_count(const.value):
            self.error(node, path, _count_problem(const.value, name),
                       "a repeat count must be a whole number from 1 to 10^18", "bad-count")

    # -- whole-program rules ---------------------------------------------------

    def check_const_order(self) -> None:
        """Report each const used before its definition."""
        for name, node, path, use_index in self.scope.const_uses:
            const = self.scope.consts[name]
            if self.order[id(const)] > use_index:
                where = f"line {const.pos.line}" if const.pos else "later"
                self.error(node, path, f"const '{name}' is used before its definition ({where})",
                           f"move const {name} above its first use", "const-after-use")

    def check_calls(self) -> None:
        """Report each call of an undefined procedure."""
        for calls in self.scope.calls.values():
            for call, path in calls:
                if call.name not in self.scope.defs:
                    hint = ("define it at the top with def NAME { ... }"
                            if call.name not in self.scope.consts
                            else f"'{call.name}' is a const, not a procedure")
                    self.error(call, path, f"call of undefined procedure '{call.name}'", hint,
                               "undefined-procedure")

    def check_recursion(self) -> None:
        """Report each cycle in the call graph once, at the call that closes it."""
        graph = {name: [c for c, _ in self.scope.calls.get(name, ()) if c.name in self.scope.defs]
                 for name in self.scope.defs}
        paths = {id(c): p for calls in self.scope.calls.values() for c, p in calls}
        state: dict[str, int] = {}  # 1: on the stack, 2: done
        for root in graph:
            if state.get(root):
                continue
            stack = [(root, iter(graph[root]))]
            chain = [root]
            state[root] = 1
            while stack:
                name, calls = stack[-1]
                call = next(calls, None)
                if call is None:
                    stack.pop()
                    chain.pop()
                    state[name] = 2
                elif state.get(call.name) == 1:
                    cycle = chain[chain.index(call.name):] + [call.name]
                    self.error(call, paths[id(call)],
                               f"recursive call: {' -> '.join(cycle)}",
                               "procedures may not call themselves, directly or through others",
                               "recursion")
                elif not state.get(call.name):
                    state[call.name] = 1
                    chain.append(call.name)
                    stack.append((call.name, iter(graph[call.name])))


def _count_problem(count, name: str | None = None) -> str:
    """What is wrong with a repeat count (``name``: the const holding it)."""
    what = f"repeat count {name} = {_shown(count)}" if name else f"repeat count {_shown(count)}"
    if isinstance(count, int) and not isinstance(count, bool) and count > MAX_COUNT:
        return f"{what} is too large: a repeat runs at most 10^18 times"
    if name:
        return f"{what} is not a positive integer"
    return f"repeat count must be a positive integer, not {_shown(count)}"


def _shown(value) -> str:
    """``repr(value)``, shortened for a huge integer (and never failing on one: Python
    refuses to print integers of more than 4,300 digits)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > _MAX_NUMBER_INT:
        return f"an integer of more than {MAX_NUMBER_DIGITS} digits"
    return repr(value)


def validate(program: Program) -> list[InspectError]:
    """Every rule violation in ``program`` (empty when it is valid), in source order."""
    validator = _Validator()
    validator.program(program)
    return sorted(validator.errors, key=lambda e: (e.line or 0, e.column or 0))
