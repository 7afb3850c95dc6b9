"""Static checker: may every controller a program calls run? (abstract interpretation over goal sets).

The abstract state is the set of goals the robot may be at, held as a bit mask
(one bit per goal). ``execute(g)`` from a state S needs a seen controller a->g
for every a in S; afterwards the robot is at g whether or not it was allowed
(so one mistake gives one error). Both branches of every ``if`` are taken
(timer values are unknown statically); a ``repeat`` re-enters its body with
the entry state joined with the body's fall-through state, but only when a
second iteration can happen; ``break`` flows to the loop's exit; procedures
are analysed once per distinct entry state and their errors name the calls
that lead to them.

Every block's effect on a non-empty entry set E has the form ``E | C`` or
``C`` (an execute forgets where the robot came from), so the loop fixed point
is reached after one re-entry and is computed directly from a block summary:
the whole check is linear in the program size (times the number of distinct
procedure entry states).
"""

from __future__ import annotations

import dataclasses
import gc
from contextlib import contextmanager
from dataclasses import field
from pathlib import Path

from inspectlang._dataclasses import dataclass
from inspectlang.errors import (
    Diagnostic, ErrorGroup, InspectError, UsageError, capped_line, split_lines,
)
from inspectlang.language.ast import (
    Break, Call, Const, Def, Execute, If, Palindrome, Program, Repeat,
)
from inspectlang.library import ORIGIN, Library, _natural

ERROR = "error"
WARNING = "warning"


def check(program: Program, library: Library) -> list[Diagnostic]:
    """Every violation of the library's transitions in ``program``, in source order.

    A program that breaks a language rule (undefined names, break outside a
    repeat, recursion...) gets those errors instead; they are what the parser
    reports too.
    """
    from inspectlang.language.semantic import validate

    with _collector_paused():
        semantic = validate(program)
        if semantic:
            return [dataclasses.replace(e.diagnostic, hint=e.hint or None) for e in semantic]
        analysis = _Analysis(program, library)
        try:
            analysis.run()
        except RecursionError:
            return [Diagnostic(ERROR, None, None, "procedure calls are nested too deeply to check",
                               "flatten some procedures: inline the innermost ones")]
        return analysis.diagnostics()


@contextmanager
def _collector_paused():
    """Pause the cyclic garbage collector: the analysis makes no cycles, and on a large
    program repeated full collections over the AST would make the check superlinear."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def possible_transitions(program: Program, library: Library) -> dict[tuple[str, str], bool]:
    """Every move a->b the program may make (any timer outcome) -> whether the library has it."""
    analysis = _Analysis(program, library, collect_moves=True)
    analysis.run()
    return analysis.moves_by_name()


def possible_positions(program: Program, library: Library) -> dict[tuple[int, int], list[str]]:
    """Where the robot may be just before each reachable statement, over every path.

    Keys are the (line, column) where a statement starts; values the goals, naturally
    sorted. A procedure's statements get the union over every call. ``program`` must
    pass ``validate`` (what the language server's hover shows).
    """
    analysis = _Analysis(program, library)
    analysis.at = {}
    analysis.run()
    return {key: analysis.goals_of(mask) for key, mask in analysis.at.items()}


MAIN = "main"
CONDITIONAL = "conditional"
VIOLATION = "violation"


def classify_moves(program: Program, library: Library, limit: int = 200_000) -> dict[tuple[str, str], str]:
    """Every possible move a->b -> "main" (made by the dry run on the library's clock),
    "conditional" (made only under some other timer outcome) or "violation" (not in the library).

    When the dry run is longer than ``limit`` executes, moves made outside every ``if`` count as main.
    """
    from inspectlang.errors import ExpansionError
    from inspectlang.language.expand import expand

    analysis = _Analysis(program, library, collect_moves=True)
    analysis.run()
    possible = analysis.moves_by_name()
    try:
        run = [library.start] + expand(program, library.durations(), start=library.start, limit=limit)
        main = set(zip(run, run[1:]))
    except ExpansionError:
        main = analysis.unconditional_moves
    return {pair: (VIOLATION if not ok else MAIN if pair in main else CONDITIONAL)
            for pair, ok in possible.items()}


# --- the analysis ---------------------------------------------------------------------

@dataclass(frozen=True)
class _Summary:
    """A block's summary for a non-empty entry set E: it falls through with
    (E if pass_fall else 0) | fall, and leaves by break with (E if pass_break else 0) | brk.
    (The docstring also spares the dataclass module writing one with inspect.signature.)"""

    pass_fall: bool
    fall: int
    pass_break: bool
    brk: int

    def falls(self, entry: int) -> int:
        """The goals the block falls through at when entered at ``entry`` (0 when nothing enters)."""
        return ((entry if self.pass_fall else 0) | self.fall) if entry else 0

    @property
    def reenters(self) -> bool:
        """Whether the block can fall through at all, so that a repeat runs it again."""
        return self.pass_fall or bool(self.fall)


_PASS = _Summary(True, 0, False, 0)


@dataclass
class _Violation:
    """A transition check that failed at one statement, merged over every way of reaching it."""

    node: object
    goal: str
    step: str  # "" for execute; the palindrome's description otherwise
    loop: Repeat | None
    proc: str | None
    state: int = 0
    bad: int = 0
    bad_first_pass: int = 0
    chains: int = 0  # how many call chains lead to the failure (each counted once)
    bad_chains: list = field(default_factory=list)  # the first CHAIN_EXAMPLES of them

    def absorb(self, other: "_Violation", call=None) -> None:
        """Merge ``other`` (found inside the procedure that ``call`` enters, when given)."""
        self.state |= other.state
        self.bad |= other.bad
        self.bad_first_pass |= other.bad_first_pass
        self.chains += other.chains
        room = CHAIN_EXAMPLES - len(self.bad_chains)
        prefix = (call,) if call is not None else ()
        self.bad_chains += [prefix + chain for chain in other.bad_chains[:room]]


CHAIN_EXAMPLES = 3  # call chains a message names; the rest are counted


class _Log:
    """What the walk of one block found, kept compact: per procedure, how many call chains
    reach it; per statement, its merged violation. Through k nested "diamonds" (a
    procedure calling the next one twice) there are 2**k chains, so chains are counted
    and only the first few kept, never listed in full."""

    __slots__ = ("calls", "violations")

    def __init__(self):
        self.calls: dict[str, int] = {}
        self.violations: dict[int, _Violation] = {}

    def add_call(self, call, inner: "_Log") -> None:
        """Fold in the log of the procedure that ``call`` enters."""
        self.calls[call.name] = self.calls.get(call.name, 0) + 1
        for name, count in inner.calls.items():
            self.calls[name] = self.calls.get(name, 0) + count
        for key, found in inner.violations.items():
            mine = self.violations.get(key)
            if mine is None:
                mine = self.violations[key] = _Violation(found.node, found.goal, found.step,
                                                         found.loop, found.proc)
            mine.absorb(found, call)


def _pos(node) -> tuple[int | None, int | None]:
    pos = getattr(node, "pos", None)
    return (pos.line, pos.column) if pos else (None, None)


def _line(node) -> str:
    line, _ = _pos(node)
    return f"line {line}" if line is not None else "an earlier line"


def _names(names) -> str:
    return ", ".join(names)


class _Analysis:
    def __init__(self, program: Program, library: Library, collect_moves: bool = False):
        self.program = program
        self.library = library
        self.consts = {s.name: s.value for s in program.body if isinstance(s, Const)}
        self.procs = {s.name: s for s in program.body if isinstance(s, Def)}
        self.masks: dict[str, int] = {}  # goal -> its bit
        self.names: list[str] = []
        for name in library.goal_names:
            self.bit(name)
        self.unknown = 0  # bits of goals the library does not declare
        self.predecessors: dict[str, int] = {}  # goal -> bits of the goals with a controller to it
        self.successors: dict[str, list[str]] = {}
        for a, b in library.transitions:
            self.predecessors[b] = self.predecessors.get(b, 0) | self.bit(a)
            self.successors.setdefault(a, []).append(b)
        self.summaries: dict[int, _Summary] = {}
        self.proc_summaries: dict[str, _Summary] = {}
        self.proc_memo: dict[tuple[str, int], tuple[int, _Log]] = {}
        self.logs: list[_Log] = [_Log()]  # a stack: one log per procedure being analysed
        self.static: dict[tuple, Diagnostic] = {}
        self.collect_moves = collect_moves
        self.moves: dict[tuple[str, str], bool] = {}
        self.unconditional_moves: set[tuple[str, str]] = set()
        self.if_depth = 0  # how many if branches enclose the statement being walked
        self.at: dict[tuple[int, int], int] | None = None  # statement start -> state (hover)

    # --- goals as bits ----------------------------------------------------------------

    def bit(self, name: str) -> int:
        """The bit of goal ``name`` (given on first use)."""
        mask = self.masks.get(name)
        if mask is None:
            mask = self.masks[name] = 1 << len(self.names)
            self.names.append(name)
        return mask

    def goals_of(self, mask: int) -> list[str]:
        """The names of the goals whose bits are set in ``mask``, in natural order."""
        names = []
        while mask:
            low = mask & -mask
            names.append(self.names[low.bit_length() - 1])
            mask ^= low
        return sorted(names, key=_natural)

    def allowed(self, goal: str) -> int:
        """The goals a move to ``goal`` may come from: those with a controller to it, and the goals
        the library does not declare."""
        # From an unknown goal nothing is reported: its own error already says what is wrong.
        return self.predecessors.get(goal, 0) | self.unknown

    # --- driving ----------------------------------------------------------------------

    def run(self) -> None:
        """Analyse the program: unknown goals, then the procedures' summaries, then the forward walk
        from the library's start."""
        self.find_unknown_goals()
        for name in _callees_first(self.procs):
            self.proc_summary(name)  # callees first: a summary never recurses through calls
        start = self.bit(self.library.start)
        _drive(self.block(self.program.body, start, start, None, None))

    def find_unknown_goals(self) -> None:
        """Report each use of a goal the library does not declare (with the closest declared name);
        their bits count as unknown."""
        declared = set(self.library.goal_names)
        for node, goal in _goal_uses(self.program.body):
            if goal in declared:
                continue
            self.unknown |= self.bit(goal)
            line, column = _pos(node)
            from difflib import get_close_matches  # here: only a misspelt goal needs it

            close = get_close_matches(goal, sorted(declared), n=1)
            hint = f"did you mean {close[0]}? " if close else ""
            names = sorted(declared - {ORIGIN}, key=_natural)
            hint += (f"the library declares {_names(names)}" if names else
                     "the library declares no goals: build it from demonstrations "
                     "(`inspectlang library build`) or add [goals.NAME] tables")
            self.static.setdefault((id(node), "unknown", goal), Diagnostic(
                ERROR, line, column, f"unknown goal {goal}: the library has no goal of that name", hint))

    # --- summaries (entry-independent effect of a block) ---------------------------------

    def summary(self, stmts) -> _Summary:
        """The entry-independent effect of the block ``stmts`` (cached)."""
        cached = self.summaries.get(id(stmts))
        if cached is not None:
            return cached
        pass_fall, fall, pass_break, brk = True, 0, False, 0
        for stmt in stmts:
            if not (pass_fall or fall):
                break
            s = self.stmt_summary(stmt)
            if s is None:
                continue
            pass_break |= pass_fall and s.pass_break
            brk |= s.brk | (fall if s.pass_break else 0)
            fall = (fall if s.pass_fall else 0) | s.fall
            pass_fall = pass_fall and s.pass_fall
        result = self.summaries[id(stmts)] = _Summary(pass_fall, fall, pass_break, brk)
        return result

    def stmt_summary(self, stmt) -> _Summary | None:
        """The effect of one statement (cached); None for a const or def."""
        key = id(stmt)
        if key not in self.summaries:
            self.summaries[key] = self.compute_summary(stmt)
        return self.summaries[key]

    def compute_summary(self, stmt) -> _Summary | None:
        """The effect of one statement, worked out from its kind; None for a const or def."""
        if isinstance(stmt, Execute):
            return _Summary(False, self.bit(stmt.goal), False, 0)
        if isinstance(stmt, Palindrome):
            return _Summary(False, self.bit(stmt.goals[0]), False, 0)
        if isinstance(stmt, Break):
            return _Summary(False, 0, True, 0)
        if isinstance(stmt, If):
            a = self.summary(stmt.then)
            b = self.summary(stmt.orelse) if stmt.orelse is not None else _PASS
            return _Summary(a.pass_fall or b.pass_fall, a.fall | b.fall,
                            a.pass_break or b.pass_break, a.brk | b.brk)
        if isinstance(stmt, Repeat):
            body = self.summary(stmt.body)
            reentry = body.fall if self.count_of(stmt) >= 2 and body.reenters else 0
            # exit = fall-through of the last round | every round's break state
            fall = body.fall | body.brk | (reentry if body.pass_break else 0)
            return _Summary(body.pass_fall or body.pass_break, fall, False, 0)
        if isinstance(stmt, Call):
            return self.proc_summary(stmt.name)
        return None  # const, def: no effect

    def proc_summary(self, name: str) -> _Summary:
        """The effect of calling procedure ``name`` (cached): a break never leaves a procedure, so
        only its fall-through counts."""
        cached = self.proc_summaries.get(name)
        if cached is None:
            body = self.summary(self.procs[name].body)
            # A break cannot leave a procedure (validate() rejects it), so only fall-through counts.
            cached = self.proc_summaries[name] = _Summary(body.pass_fall, body.fall, False, 0)
        return cached

    def count_of(self, stmt: Repeat) -> int:
        """The repeat's count (a const's value when it names one)."""
        count = stmt.count
        return self.consts[count] if isinstance(count, str) else count

    # --- the forward walk -------------------------------------------------------------------
    #
    # state: the goals the robot may be at; first: those it may be at without the innermost
    # loop having re-entered (to say "when the repeat runs again"); loop: that loop.

    def block(self, stmts, state: int, first: int, loop, proc):
        """Walk ``stmts`` from ``state``; returns (fall-through state, its first-pass part, break state).

        A generator run by :func:`_drive`: it yields each inner walk (a branch, a loop
        body, a procedure) and is sent its result, so that a chain of thousands of
        nested calls needs no Python stack.
        """
        brk = 0
        for index, stmt in enumerate(stmts):
            if not state:
                self.unreachable(stmts, index)
                break
            if self.at is not None and stmt.pos is not None:
                key = (stmt.pos.line, stmt.pos.column)
                self.at[key] = self.at.get(key, 0) | state
            kind = type(stmt)
            if kind is Execute:
                self.move(stmt, state, first, stmt.goal, "", loop, proc)
                state = self.bit(stmt.goal)
                first = state if first else 0
            elif kind is Palindrome:
                self.palindrome(stmt, state, first, loop, proc)
                state = self.bit(stmt.goals[0])
                first = state if first else 0
            elif kind is If:
                self.if_depth += 1
                fall, fall_first, b1 = yield self.block(stmt.then, state, first, loop, proc)
                if stmt.orelse is not None:
                    other, other_first, b2 = yield self.block(stmt.orelse, state, first, loop,
                                                              proc)
                else:
                    other, other_first, b2 = state, first, 0
                self.if_depth -= 1
                state, first, brk = fall | other, fall_first | other_first, brk | b1 | b2
            elif kind is Repeat:
                state, first = yield self.repeat(stmt, state, first, proc)
            elif kind is Break:
                brk |= state
                state = first = 0
            elif kind is Call:
                state, first = yield self.call(stmt, state, first, proc)
        return state, first, brk

    def unreachable(self, stmts, index: int) -> None:
        """Warn that ``stmts[index]`` is never reached, naming the break (or the statement whose
        every path breaks) before it; a const or def is left alone."""
        node = stmts[index]
        if isinstance(node, (Const, Def)):
            return
        line, column = _pos(node)
        cause = next(s for s in reversed(stmts[:index]) if not isinstance(s, (Const, Def)))
        if isinstance(cause, Break):
            message = f"unreachable code: the break on {_line(cause)} always leaves the loop first"
        else:
            message = f"unreachable code: every path through the statement on {_line(cause)} ends in break"
        self.static.setdefault((id(node), "unreachable"), Diagnostic(
            WARNING, line, column, message,
            "remove the statements after the break, or make the break conditional with if"))

    def repeat(self, stmt: Repeat, state: int, first: int, proc):
        """The walk of a repeat (a generator, like :meth:`block`): (exit state, its first-pass part)."""
        body = self.summary(stmt.body)
        count = self.count_of(stmt)
        if count >= 2 and not body.reenters:
            line, column = _pos(stmt)
            self.static.setdefault((id(stmt), "no-reentry"), Diagnostic(
                WARNING, line, column,
                f"repeat {stmt.count} never runs its body a second time: every path through it ends in break",
                "remove the repeat (the body runs once) or make the break conditional with if"))
        entry = state
        if count >= 2:
            entry |= body.falls(state)
        fall, _, brk = yield self.block(stmt.body, entry, state, stmt, proc)
        return fall | brk, self.stmt_summary(stmt).falls(first)

    def call(self, stmt: Call, state: int, first: int, proc):
        """The walk of a call (a generator, like :meth:`block`): (exit state, its first-pass part)."""
        name = stmt.name
        key = (name, state)
        memo = self.proc_memo.get(key)
        if memo is None:
            self.logs.append(_Log())
            fall, _, _ = yield self.block(self.procs[name].body, state, state, None, name)
            memo = self.proc_memo[key] = (fall, self.logs.pop())
        fall, inner = memo
        self.logs[-1].add_call(stmt, inner)
        return fall, self.proc_summary(name).falls(first)

    # --- checks ------------------------------------------------------------------------------

    def move(self, node, state: int, first: int, goal: str, step: str, loop, proc) -> None:
        """Check the move to ``goal`` from every goal in ``state``; a failure is merged into the
        current log's violation for ``node``."""
        if self.collect_moves:
            self.record_moves(state, goal)
        if self.unknown & self.bit(goal):
            return  # an unknown goal: reported once, by find_unknown_goals
        bad = state & ~self.allowed(goal)
        if bad:
            found = _Violation(node, goal, step, loop, proc, state, bad, bad & first, 1,
                               [()] if proc is not None else [])
            mine = self.logs[-1].violations.get(id(node))
            if mine is None:
                self.logs[-1].violations[id(node)] = found
            else:
                mine.absorb(found)

    def palindrome(self, node: Palindrome, state: int, first: int, loop, proc) -> None:
        """Check a palindrome: its first step as a move from ``state``, each step inside it against
        the library's transitions."""
        goals = node.goals
        shown = f"palindrome({', '.join(goals)})"
        self.move(node, state, first, goals[0], f"the first step of {shown}", loop, proc)
        route = goals + goals[-2::-1]
        for i, (a, b) in enumerate(zip(route, route[1:]), start=2):
            if self.collect_moves:
                self.record_moves(self.bit(a), b)
            if (a, b) in self.library.transitions or self.unknown & (self.bit(a) | self.bit(b)):
                continue
            line, column = _pos(node)
            self.static.setdefault((id(node), "palindrome", a, b), Diagnostic(
                ERROR, line, column,
                f"no controller from {a} to {b} was seen in the demonstrations "
                f"(step {i} of {shown}, which goes {' '.join(route)})",
                self.hint([a], b)))

    def record_moves(self, state: int, goal: str) -> None:
        """Note each move from a goal in ``state`` to ``goal`` and whether the library allows it;
        outside every if, also as unconditional."""
        allowed = self.allowed(goal)
        for source in self.goals_of(state):
            self.moves[(source, goal)] = bool(allowed & self.bit(source))
            if not self.if_depth:
                self.unconditional_moves.add((source, goal))

    def moves_by_name(self) -> dict[tuple[str, str], bool]:
        """The moves recorded (pair -> allowed), less those from undeclared goals."""
        return {pair: ok for pair, ok in self.moves.items() if pair[0] not in self.unknown_names()}

    def unknown_names(self) -> set[str]:
        """The names of the goals the library does not declare."""
        return set(self.goals_of(self.unknown))

    # --- reporting ------------------------------------------------------------------------------

    def hint(self, sources, goal: str) -> str:
        """The fix for a move from ``sources`` to ``goal``: where each source can go, and where
        ``goal`` can be reached from."""
        parts = []
        for source in sources:
            after = sorted(self.successors.get(source, ()), key=_natural)
            parts.append(f"from {source} the robot can go to {_names(after)}" if after
                         else f"no controller from {source} was seen at all")
        before = self.goals_of(self.predecessors.get(goal, 0))
        parts.append(f"{goal} can be reached from {_names(before)}" if before
                     else f"no controller to {goal} was seen at all")
        return "; ".join(parts)

    def diagnostics(self) -> list[Diagnostic]:
        """Every finding, sorted by position: the merged violations, a warning per procedure never
        called, and the static findings."""
        found = [self.violation(v) for v in self.logs[0].violations.values()]
        for name, proc in self.procs.items():
            if name not in self.logs[0].calls:
                line, column = _pos(proc)
                self.static[(id(proc), "uncalled")] = Diagnostic(
                    WARNING, line, column, f"procedure {name} is never called, so it was not checked",
                    f"call it as {name}() or remove it")
        found += self.static.values()
        order = {ERROR: 0, WARNING: 1}
        return sorted(found, key=lambda d: (d.line or 0, d.column or 0, order[d.severity], d.message))

    def violation(self, v: _Violation) -> Diagnostic:
        """The error for one merged violation, with notes on the palindrome step, where the robot
        may be, the repeat's next round and the call chains."""
        bad = self.goals_of(v.bad)
        message = f"no controller from {' or '.join(bad)} to {v.goal} was seen in the demonstrations"
        notes = []
        if v.step:
            notes.append(v.step)
        if v.state != v.bad:
            notes.append(f"the robot may be at {_names(self.goals_of(v.state))} here")
        only_again = v.bad & ~v.bad_first_pass
        if only_again and v.loop is not None:
            who = _names(self.goals_of(only_again))
            verb = "is" if only_again == v.bad else "may be"
            notes.append(f"it {verb} at {who} when the repeat on {_line(v.loop)} runs again")
        if v.proc is not None:
            notes.append(self.call_note(v))
        if notes:
            message += " (" + "; ".join(n for n in notes if n) + ")"
        line, column = _pos(v.node)
        return Diagnostic(ERROR, line, column, message, self.hint(bad, v.goal))

    def call_note(self, v: _Violation) -> str:
        """Which calls of the procedure lead to the failure: every call, or the first few chains and
        how many more."""
        # Each chain is walked once, and a failure inside a procedure is reached only through
        # chains that enter it, so equal counts mean every chain fails.
        every = self.logs[0].calls.get(v.proc, 0)
        if every > 1 and v.chains >= every:
            return f"in every call of {v.proc}"
        shown = [_chain_text(chain) for chain in v.bad_chains[:CHAIN_EXAMPLES]]
        more = f" and {v.chains - CHAIN_EXAMPLES:,} more" if v.chains > CHAIN_EXAMPLES else ""
        return f"when {v.proc} is called from {', '.join(shown)}{more}"


def _chain_text(chain) -> str:
    """Where the call named last in ``chain`` is, and the calls that led to it."""
    text = _line(chain[-1])
    if len(chain) > 1:
        text += " (reached through " + ", then ".join(f"{c.name}() on {_line(c)}" for c in chain[:-1]) + ")"
    return text


def _drive(walk):
    """Run a generator walk to its result on an explicit stack: each inner walk it yields
    runs to completion and its result is sent back (Python recursion would stop at a
    chain of about 300 nested procedure calls)."""
    stack, value = [walk], None
    while True:
        try:
            inner = stack[-1].send(value)
        except StopIteration as done:
            stack.pop()
            if not stack:
                return done.value
            value = done.value
        else:
            stack.append(inner)
            value = None


def _callees_first(procs: dict) -> list[str]:
    """Procedure names with every procedure after the ones it calls (the call graph has no
    cycle: validate() rejects recursion). Iterative, for the same reason as :func:`_drive`."""
    calls = {name: [s.name for s in _statements(proc.body) if isinstance(s, Call)
                    and s.name in procs] for name, proc in procs.items()}
    order, done = [], set()
    for root in procs:
        pending = [(root, iter(calls[root]))]
        while pending:
            name, callees = pending[-1]
            callee = next(callees, None)
            if callee is None:
                pending.pop()
                if name not in done:
                    done.add(name)
                    order.append(name)
            elif callee not in done:
                pending.append((callee, iter(calls[callee])))
    return order


def _statements(stmts):
    """Every statement in ``stmts``, nested ones too."""
    pending = [iter(stmts)]
    while pending:
        stmt = next(pending[-1], None)
        if stmt is None:
            pending.pop()
            continue
        yield stmt
        if isinstance(stmt, (Repeat, Def)):
            pending.append(iter(stmt.body))
        elif isinstance(stmt, If):
            pending.append(iter(stmt.then + (stmt.orelse or ())))


def _goal_uses(stmts) -> list[tuple[object, str]]:
    """(statement, goal) for every goal named anywhere in ``stmts``, in source order."""
    uses = []
    pending = [iter(stmts)]  # an explicit stack: nested generators would cost O(depth) per goal
    while pending:
        stmt = next(pending[-1], None)
        if stmt is None:
            pending.pop()
        elif isinstance(stmt, Execute):
            uses.append((stmt, stmt.goal))
        elif isinstance(stmt, Palindrome):
            uses += [(stmt, goal) for goal in dict.fromkeys(stmt.goals)]
        elif isinstance(stmt, (Repeat, Def)):
            pending.append(iter(stmt.body))
        elif isinstance(stmt, If):
            pending.append(iter(stmt.then + (stmt.orelse or ())))
    return uses


# --- checking files (`inspectlang check`) ------------------------------------------------------


@dataclass(frozen=True)
class FileCheck:
    """What checking one program file found: its ``findings`` (each naming the file), or the
    ``error`` that stopped the check of that file (unreadable, unparsable, no library)."""

    file: str  # as the user named it ('<stdin>' for '-')
    findings: tuple[Diagnostic, ...] = ()
    source: str | None = None  # the program's text, when it was read and parsed
    error: InspectError | None = None

    @property
    def problem(self) -> bool:
        """True when the file could not be checked for a reason that is not a finding in it
        (a missing file, a library that does not load): exit code 2, reported on stderr."""
        return self.error is not None and self.error.exit_code != 1

    def text(self, limit: int | None = None, how: str = "fix these first") -> list[str]:
        """The findings as ``check`` prints them: at most ``limit`` (None or 0: all), then
        an "N more" line saying ``how`` to see the rest."""
        if self.problem:
            return []
        if self.error is not None:
            if isinstance(self.error, ErrorGroup):
                return [self.error.format(limit, how)]
            return [str(self.error)]
        lines = split_lines(self.source or "")  # once per file: each finding quotes one line
        shown = self.findings[:limit] if limit else self.findings
        return [d.format(self.file, lines) for d in shown] + capped_line(len(self.findings), limit, how)


@dataclass(frozen=True)
class CheckReport:
    """Every program checked by :func:`check_files`, in order, and the libraries used."""

    files: tuple[FileCheck, ...]
    library: str | None = None  # the library given for every program (None: the nearest one)
    libraries: dict = field(default_factory=dict)  # program -> the library.toml that checked it

    @property
    def findings(self) -> list[Diagnostic]:
        """Every finding of every file, in order (a file that stopped early gives its errors)."""
        return [d for f in self.files for d in f.findings]

    @property
    def errors(self) -> int:
        """How many findings are errors."""
        return sum(d.severity == ERROR for d in self.findings)

    @property
    def warnings(self) -> int:
        """How many findings are not errors."""
        return len(self.findings) - self.errors

    @property
    def exit_code(self) -> int:
        """0 when clean, 1 on any error, 2 on a usage or library problem (the worst wins)."""
        worst = max((f.error.exit_code for f in self.files if f.problem), default=0)
        return max(worst, 1 if self.errors else 0)

    def to_json(self) -> dict:
        """The report as `inspectlang check --format json` prints it (docs/checker.md)."""
        return {"version": 1, "library": self.library, "libraries": dict(self.libraries),
                "files": [f.file for f in self.files], "errors": self.errors,
                "warnings": self.warnings,
                "diagnostics": [{"file": d.file, **d.to_dict()} for d in self.findings]}


def check_files(names, library: str | Path | Library | None = None) -> CheckReport:
    """Check the programs ``names`` (files, folders searched for *.insp, '-' for standard
    input) against ``library`` (a Library, a library.toml or its folder; None: for each
    program, the nearest library.toml in its folder or a folder above).

    A file that cannot be read or parsed, or has no library, is reported in its
    :class:`FileCheck` and the others are still checked; a ``library`` given that does
    not load raises its LibraryError at once.
    """
    from inspectlang.language.files import display_name, program_paths, read_program

    libraries = _Libraries(library)
    checked = []
    for name in program_paths(list(names)):
        shown = display_name(name)
        try:
            text, program = read_program(name)
            found = libraries.for_program(name)
        except InspectError as err:
            errors = err.errors if isinstance(err, ErrorGroup) else [err]
            findings = tuple(dataclasses.replace(e.diagnostic, file=e.file or shown) for e in errors)
            checked.append(FileCheck(shown, findings, error=err))
            continue
        findings = tuple(dataclasses.replace(d, file=shown) for d in check(program, found))
        checked.append(FileCheck(shown, findings, text))
    return CheckReport(tuple(checked), libraries.name, libraries.paths)


class _Libraries:
    """The library for each program: the one given for all, else the nearest library.toml."""

    def __init__(self, given):
        self.shared = None  # a broken one stops at once
        if isinstance(given, Library):
            self.shared = given
            self.name = None if given.root is None else str(given.root)
        elif given is not None:
            self.shared = Library.load(given)
            self.name = str(given)
        else:
            self.name = None
        self.loaded: dict = {}
        self.paths: dict[str, str | None] = {}  # program -> its library, for the JSON report

    def for_program(self, name: str):
        """The library for program ``name``: the one given for all, else the nearest library.toml
        above it (loaded once; a broken one raises for each program)."""
        from inspectlang.language.files import display_name
        from inspectlang.library import nearest_library

        if self.shared is not None:
            self.paths[display_name(name)] = self.name
            return self.shared
        folder = Path.cwd() if name == "-" else Path(name).resolve().parent
        path = nearest_library(folder)
        self.paths[display_name(name)] = str(path) if path else None
        if path is None:
            raise UsageError("no library.toml in this program's folder or any folder above",
                             file=display_name(name),
                             hint="pass --library PATH, or put a library.toml beside the programs")
        if path not in self.loaded:
            try:
                self.loaded[path] = Library.load(path)
            except InspectError as err:  # kept, so that each program it checks says so
                self.loaded[path] = err
        found = self.loaded[path]
        if isinstance(found, InspectError):
            raise found
        return found


__all__ = ["check", "check_files", "CheckReport", "FileCheck", "Diagnostic", "possible_transitions",
           "classify_moves", "ERROR", "WARNING", "MAIN", "CONDITIONAL", "VIOLATION"]
