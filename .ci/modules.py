"""No import circle inside any crate: the modules of each crate, with an edge
from a module to every sibling (or cousin) module whose items it names through
`crate::`, `super::` or `self::` paths, must form a DAG. A module naming its
own ancestors or descendants is not a circle (a parent declares its children;
`crate::Error` lives at the root). Re-exports (`pub use a::B;`) resolve to the
module that defines the item. Exits 1 naming every circle.

`python3 .ci/modules.py --graph` prints each crate's module graph."""
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
IDENT = r"[A-Za-z_][A-Za-z0-9_]*"


def strip_comments(text):
    """The source without line comments and string literals (crude but enough
    for paths: doc links and messages never count)."""
    text = re.sub(r'"(?:\\.|[^"\\])*"', '""', text)
    return "\n".join(line.split("//", 1)[0] for line in text.splitlines())


def modules_of(src):
    """Module path (tuple) → file, for every file module under `src`."""
    out = {}
    for f in src.rglob("*.rs"):
        rel = f.relative_to(src).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] in ("lib", "main") and len(parts) == 1:
            parts = []
        elif parts[-1] == "mod":
            parts = parts[:-1]
        elif len(parts) == 1 and parts[0] != "lib" and (src / "bin").exists() and f.parent.name == "bin":
            continue
        if parts and parts[0] == "bin":
            continue
        out[tuple(parts)] = f
    return out


def expand(prefix, body):
    """`a::{b, c::{d, e}}` → ['a::b', 'a::c::d', 'a::c::e'] (prefix included)."""
    body = body.strip()
    m = re.match(r"^(.*?)\{(.*)\}$", body, re.S)
    if not m:
        return [prefix + body] if body else [prefix.rstrip(":")]
    head, inner = m.group(1), m.group(2)
    parts, depth, cur = [], 0, ""
    for ch in inner:
        if ch == "{":
            depth += 1
        elif ch == "}":
            depth -= 1
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    parts.append(cur)
    out = []
    for p in parts:
        if p.strip():
            out.extend(expand(prefix + head, p))
    return out


def paths_in(text):
    """Every `crate::…`, `super::…` and `self::…` path in `text`, with the
    inline-module depth it appears at (`mod tests { use super::*; }` is 1)."""
    out = []
    depth = 0
    for chunk in re.split(r"(\bmod\s+" + IDENT + r"\s*\{)", text):
        if re.match(r"\bmod\s+" + IDENT + r"\s*\{", chunk):
            depth += 1
            continue
        for m in re.finditer(r"\buse\s+((?:crate|super|self)\b[^;]*);", chunk, re.S):
            for p in expand("", m.group(1)):
                out.append((re.sub(r"\s+", "", p).split(" as ")[0], depth))
        without_uses = re.sub(r"\buse\s+[^;]*;", "", chunk, flags=re.S)
        for m in re.finditer(r"\b((?:crate|super|self)(?:::" + IDENT + r")+)", without_uses):
            out.append((m.group(1), depth))
    return out


def reexports(text):
    """Name → path of every `pub use path::Name;` (and groups) in a module."""
    out = {}
    for m in re.finditer(r"\bpub(?:\([^)]*\))?\s+use\s+([^;]*);", text, re.S):
        for p in expand("", m.group(1)):
            p = re.sub(r"\s+", "", p)
            name = p.split("::")[-1]
            if " as " in m.group(1):
                continue
            out[name] = p
    return out


def resolve(modules, exports, here, path, seen=0):
    """The module (tuple) that `path`, written in module `here`, names."""
    segs = path.split("::")
    if segs[0] == "crate":
        cur, segs = (), segs[1:]
    elif segs[0] == "super":
        cur = here
        while segs and segs[0] == "super":
            cur, segs = cur[:-1], segs[1:]
    elif segs[0] == "self":
        cur, segs = here, segs[1:]
    else:
        cur = here
    for i, s in enumerate(segs):
        if cur + (s,) in modules:
            cur = cur + (s,)
            continue
        target = exports.get(cur, {}).get(s)
        if target and seen < 8 and not target.startswith(("crate", "super", "self")):
            target = "self::" + target
        if target and seen < 8:
            return resolve(modules, exports, cur, target, seen + 1)
        break
    return cur


def related(a, b):
    return a[: len(b)] == b or b[: len(a)] == a


def crate_graph(src):
    modules = modules_of(src)
    texts = {m: strip_comments(f.read_text()) for m, f in modules.items()}
    exports = {m: reexports(t) for m, t in texts.items()}
    edges = {m: set() for m in modules}
    for m, t in texts.items():
        for path, depth in paths_in(t):
            here = m + ("<inline>",) * depth
            if path.startswith("super") and depth:
                path = "self" + path[len("super"):] if path.count("super") == 1 else path
                here = m
            target = resolve(modules, exports, here if not depth else m, path)
            if target in modules and not related(m, target):
                edges[m].add(target)
    return edges


def cycles(edges):
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def name(m):
    return "::".join(m) or "(root)"


def main():
    show = "--graph" in sys.argv
    problems = []
    crates = sorted(p for p in (ROOT / "crates").iterdir() if (p / "src").is_dir())
    for crate in crates:
        edges = crate_graph(crate / "src")
        if show:
            print(f"{crate.name}:")
            for m in sorted(edges):
                if m:
                    deps = ", ".join(name(d) for d in sorted(edges[m])) or "-"
                    print(f"  {name(m)} -> {deps}")
        for comp in cycles(edges):
            problems.append(
                f"{crate.name}: import circle among " + ", ".join(name(m) for m in comp)
                + " (" + "; ".join(
                    f"{name(a)} -> {name(b)}" for a in comp for b in sorted(edges[a]) if b in comp
                ) + ")"
            )
    for p in problems:
        print(f"modules: {p}")
    if problems:
        sys.exit(1)
    print(f"modules: {len(crates)} crates, no import circle inside any")


main()
