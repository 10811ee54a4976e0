"""A small static check of compute shaders' barrier() placement (tests/gpu/test_barrier_flow.py):
barrier() must be reached in uniform control flow, so no barrier() may sit under a condition
(if, loop) that depends on the invocation, and no invocation may leave early (return, or
continue/break out of a loop that holds a barrier) on such a condition. On llvmpipe a work group
runs as one SIMD loop and such code usually works; on NVIDIA (a barrier counted per thread, warps
scheduled independently) it hangs or lets threads read shared memory before it is written.

"Depends on the invocation" is a taint: gl_LocalInvocationID / Index and gl_GlobalInvocationID,
and every local variable, function parameter or function result computed from them (also by
assignment under a tainted condition). Globals (shared arrays, buffers, uniforms) are not
tainted by name: a read is tainted when its index is, since every invocation reading the same
word after a barrier reads the same value. Preprocessing (#if, object-like #define) is done
here on the final source ShaderLibrary.expand gives, so each variant is checked as compiled.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

SEEDS = {"gl_LocalInvocationID", "gl_LocalInvocationIndex", "gl_GlobalInvocationID"}
_TOKEN = re.compile(r"\w+|<<=|>>=|==|!=|<=|>=|&&|\|\||\+\+|--|[-+*/%&|^]=|<<|>>|\S")
_ASSIGN = {"=", "+=", "-=", "*=", "/=", "%=", "&=", "|=", "^=", "<<=", ">>="}
_KEYWORDS = {"if", "for", "while", "do", "else", "return", "break", "continue", "true", "false"}


def preprocess(text: str) -> str:
    """Comments out, #if / #ifdef / #ifndef / #elif / #else / #endif resolved, object-like
    #defines substituted (what a GLSL compiler sees of this variant)."""
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    text = re.sub(r"//[^\n]*", "", text)
    macros: dict[str, str] = {}
    stack: list[list[bool]] = []  # [this branch active, a branch was taken]
    out = []

    def expand(s: str, depth: int = 0) -> str:
        s2 = re.sub(r"\b\w+\b", lambda m: macros.get(m.group(0), m.group(0)), s)
        return s2 if s2 == s or depth > 8 else expand(s2, depth + 1)

    def value(expr: str) -> bool:
        expr = re.sub(r"defined\s*\(?\s*(\w+)\s*\)?", lambda m: "1" if m.group(1) in macros else "0", expr)
        expr = expand(expr)
        expr = re.sub(r"\b[A-Za-z_]\w*\b", "0", expr)  # undefined names are 0
        expr = expr.replace("&&", " and ").replace("||", " or ").replace("/", "//")
        expr = re.sub(r"!(?!=)", " not ", expr)
        return bool(eval(re.sub(r"(\d+)[uU]\b", r"\1", expr)))  # noqa: S307 (our own shaders)

    for line in text.splitlines():
        d = re.match(r"\s*#\s*(\w+)\s*(.*)", line)
        active = all(frame[0] for frame in stack)
        if not d:
            out.append(expand(line) if active else "")
            continue
        word, rest = d.group(1), d.group(2).strip()
        if word in ("if", "ifdef", "ifndef"):
            on = active and (value(rest) if word == "if" else (rest in macros) == (word == "ifdef"))
            stack.append([on, on])
        elif word == "elif":
            parent = all(f[0] for f in stack[:-1])
            on = parent and not stack[-1][1] and value(rest)
            stack[-1] = [on, stack[-1][1] or on]
        elif word == "else":
            parent = all(f[0] for f in stack[:-1])
            stack[-1] = [parent and not stack[-1][1], True]
        elif word == "endif":
            stack.pop()
        elif word == "define" and active:
            m = re.match(r"(\w+)(\(.*?\))?\s*(.*)", rest)
            if not m.group(2):
                macros[m.group(1)] = m.group(3) or "1"
        out.append("")
    return "\n".join(out)


@dataclass
class Node:
    kind: str                  # block | if | loop | simple
    tokens: list = field(default_factory=list)   # simple: the statement; if/loop: the condition
    children: list = field(default_factory=list)
    pos: int = 0               # order of a simple statement in its function


def _parse_statement(toks, i, counter):
    t = toks[i]
    if t == "{":
        block, i = Node("block"), i + 1
        while toks[i] != "}":
            node, i = _parse_statement(toks, i, counter)
            block.children.append(node)
        return block, i + 1
    if t in ("if", "while", "for"):
        j, depth = i + 1, 0
        while True:
            depth += {"(": 1, ")": -1}.get(toks[j], 0)
            j += 1
            if depth == 0:
                break
        head = toks[i + 2:j - 1]
        body, k = _parse_statement(toks, j, counter)
        node = Node("if" if t == "if" else "loop", head, [body])
        if t == "for":  # init ; cond ; step: the init runs once, outside the condition
            semi = [n for n, x in enumerate(head) if x == ";"]
            node.children.insert(0, Node("simple", head[:semi[0]], pos=next(counter)))
            node.tokens = head[semi[0] + 1:]
        if t == "if" and k < len(toks) and toks[k] == "else":
            other, k = _parse_statement(toks, k + 1, counter)
            node.children.append(other)
        return node, k
    j, depth = i, 0
    while toks[j] != ";" or depth:
        depth += {"(": 1, ")": -1, "[": 1, "]": -1}.get(toks[j], 0)
        j += 1
    return Node("simple", toks[i:j], pos=next(counter)), j + 1


def functions(source: str) -> tuple[dict, set]:
    """{name: ([(param, out or inout)], body Node)} of the preprocessed ``source``, and the
    global names."""
    toks = _TOKEN.findall(source)
    funcs, globals_, i, depth = {}, set(), 0, 0
    while i < len(toks):
        if depth == 0 and re.match(r"\w+$", toks[i]) and i + 2 < len(toks) and toks[i + 1] == "(":
            j = toks.index(")", i)
            if j + 1 < len(toks) and toks[j + 1] == "{" and toks[i] not in _KEYWORDS:
                params = [(p.split()[-1], bool({"out", "inout"} & set(p.split())))
                          for p in " ".join(toks[i + 2:j]).split(",") if p.strip() not in ("", "void")]
                name = toks[i]
                body, i = _parse_statement(toks, j + 1, iter(range(1 << 30)))
                funcs[name] = (params, body)
                continue
        depth += {"{": 1, "}": -1}.get(toks[i], 0)
        if re.match(r"[A-Za-z_]\w*$", toks[i]):
            globals_.add(toks[i])
        i += 1
    return funcs, globals_


def _names(tokens) -> set:
    return {t for t in tokens if re.match(r"[A-Za-z_]\w*$", t)}


def _calls(tokens, funcs) -> list:
    """(function, [argument token lists]) of the user-function calls in ``tokens``."""
    out = []
    for n, t in enumerate(tokens):
        if t in funcs and n + 1 < len(tokens) and tokens[n + 1] == "(":
            args, depth, cur = [], 0, []
            for x in tokens[n + 2:]:
                if x in "([":
                    depth += 1
                elif x in ")]":
                    if depth == 0:
                        break
                    depth -= 1
                if x == "," and depth == 0:
                    args.append(cur)
                    cur = []
                else:
                    cur.append(x)
            out.append((t, args + [cur]))
    return out


def _targets(tokens) -> list:
    """Names a simple statement assigns (declarations with several declarators included)."""
    out, depth = [], 0
    for n, t in enumerate(tokens):
        depth += {"(": 1, ")": -1, "[": 1, "]": -1}.get(t, 0)
        if depth == 0 and (t in _ASSIGN or t in ("++", "--")):
            k = n - 1
            while k >= 0 and tokens[k] == "]":  # skip index groups: a[i][j] = ...
                level = 0
                while True:
                    level += {"]": 1, "[": -1}.get(tokens[k], 0)
                    k -= 1
                    if level == 0:
                        break
            if t in ("++", "--") and (k < 0 or not re.match(r"\w+$", tokens[k])):
                k = n + 1
            if 0 <= k < len(tokens):
                out.append(tokens[k])
    return out


class Flow:
    """The taint of every function of one preprocessed compute shader, then its violations."""

    def __init__(self, source: str):
        self.funcs, self.globals = functions(source)
        self.tainted = {f: set() for f in self.funcs}  # tainted locals (and parameters) per function
        self.returns = set()                            # functions whose result is tainted
        self.barriers = {"barrier"}                     # functions that reach a barrier()
        for _ in range(20):
            before = (sum(map(len, self.tainted.values())), len(self.returns), len(self.barriers))
            for name, (params, body) in self.funcs.items():
                self._taint(name, body, False)
                if self._sites(body):
                    self.barriers.add(name)
            if before == (sum(map(len, self.tainted.values())), len(self.returns), len(self.barriers)):
                break

    def dependent(self, func, tokens) -> bool:
        """Whether ``tokens`` (an expression or statement of ``func``) depends on the invocation;
        a call is as dependent as its function's result (its arguments count in the callee)."""
        names, n = set(), 0
        while n < len(tokens):
            t = tokens[n]
            if t in self.funcs and n + 1 < len(tokens) and tokens[n + 1] == "(" and t not in self.returns:
                depth, n = 0, n + 1
                while True:
                    depth += {"(": 1, ")": -1}.get(tokens[n], 0)
                    n += 1
                    if depth == 0:
                        break
                continue
            names.add(t)
            n += 1
        return bool(names & SEEDS or names & self.tainted[func] or names & self.returns)

    def _taint(self, func, node, under):
        if node.kind == "simple":
            dep = under or self.dependent(func, node.tokens)
            if dep:
                self.tainted[func].update(t for t in _targets(node.tokens) if t not in self.globals)
            if node.tokens[:1] == ["return"] and len(node.tokens) > 1 and dep:
                self.returns.add(func)
            for callee, args in _calls(node.tokens, self.funcs):
                params = self.funcs[callee][0]
                for (param, _), arg in zip(params, args):
                    if self.dependent(func, arg):
                        self.tainted[callee].add(param)
                if under or any(self.dependent(func, a) for a in args) or callee in self.returns:
                    # what the callee writes to its out / inout parameters
                    self.tainted[func].update(a[0] for (_, out), a in zip(params, args)
                                              if out and len(a) == 1 and a[0] not in self.globals)
            return
        cond = node.kind != "block" and self.dependent(func, node.tokens)
        for child in node.children:
            self._taint(func, child, under or cond)

    def _sites(self, node) -> list:
        """Positions of the simple statements under ``node`` that reach a barrier()."""
        if node.kind == "simple":
            hit = any(t in self.barriers and n + 1 < len(node.tokens) and node.tokens[n + 1] == "("
                      for n, t in enumerate(node.tokens))
            return [node.pos] if hit else []
        return [p for c in node.children for p in self._sites(c)]

    def violations(self) -> list[str]:
        found = []
        for func, (_, body) in self.funcs.items():
            every = self._sites(body)
            self._check(func, body, False, [], every, found)
        return found

    def _check(self, func, node, under, loops, every, found):
        if node.kind == "simple":
            word = node.tokens[0] if node.tokens else ""
            if under and self._sites(node):
                found.append(f"{func}: barrier in thread-dependent control flow: {' '.join(node.tokens)}")
            if under and word in ("continue", "break") and loops and self._sites(loops[-1]):
                found.append(f"{func}: thread-dependent {word} out of a loop that holds a barrier")
            if under and word == "return":
                later = [p for p in every if p > node.pos] + [p for loop in loops for p in self._sites(loop)]
                if later:
                    found.append(f"{func}: thread-dependent return before a barrier")
            return
        cond = node.kind != "block" and self.dependent(func, node.tokens)
        inner = loops + [node] if node.kind == "loop" else loops
        for n, child in enumerate(node.children):
            # a for loop's init (its first child) runs before the condition is tested
            init = node.kind == "loop" and n == 0 and len(node.children) == 2
            self._check(func, child, under or (cond and not init), loops if init else inner, every, found)
