#!/usr/bin/env python3
"""Fails when a C++ function in the given folders is longer than a limit.

Usage: check_function_length.py [--max LINES] [--longest] PATH...

PATH is a folder (its *.cc and *.h files, not recursing) or a file. A function's length
is the number of lines from its opening brace to its closing brace, both included; lambdas
and local classes count toward the function they stand in, member functions defined in a
class body count on their own. Exit status: 0 when every function is within the limit, 1
when one is not (each is listed), 2 on bad arguments. --longest also prints the longest
function found.

The scan is lexical: comments, string and character literals and preprocessor lines are
blanked out, then a brace opens a function when the text before it (back to the previous
';', '{' or '}') ends in a parameter list, optionally followed by qualifiers, a trailing
return type or a constructor's member initializers, and no function encloses it.
"""

import argparse
import pathlib
import re
import sys

CONTROL = {"if", "for", "while", "switch", "catch", "return", "sizeof", "decltype", "alignof", "static_assert"}
QUALIFIERS = re.compile(r"^(\s|const|noexcept(\([^()]*\))?|override|final|mutable|volatile|&|&&|->[^{;]*)*$")


def blank_comments_and_literals(text):
    """The text with comments, literals and preprocessor lines replaced by spaces (newlines kept)."""
    out = []
    i = 0
    n = len(text)
    at_line_start = True
    while i < n:
        c = text[i]
        if at_line_start and c == "#":
            # A preprocessor line, with its continuations.
            while i < n and text[i] != "\n":
                if text[i] == "\\" and i + 1 < n and text[i + 1] == "\n":
                    out.append(" \n")
                    i += 2
                    continue
                out.append(" ")
                i += 1
            continue
        if c == "/" and text.startswith("//", i):
            while i < n and text[i] != "\n":
                out.append(" ")
                i += 1
            continue
        if c == "/" and text.startswith("/*", i):
            end = text.find("*/", i + 2)
            end = n if end < 0 else end + 2
            out.append("".join(ch if ch == "\n" else " " for ch in text[i:end]))
            i = end
            continue
        if c == "R" and text.startswith('R"', i) and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")):
            open_paren = text.find("(", i + 2)
            delimiter = text[i + 2:open_paren]
            end = text.find(")" + delimiter + '"', open_paren)
            end = n if end < 0 else end + len(delimiter) + 2
            out.append("".join(ch if ch == "\n" else " " for ch in text[i:end]))
            i = end
            continue
        if c in "\"'":
            if c == "'" and i > 0 and text[i - 1].isalnum():  # a digit separator: 1'000'000
                out.append(" ")
                i += 1
                continue
            j = i + 1
            while j < n and text[j] != c and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            out.append(" " * (min(j + 1, n) - i))
            i = j + 1
            continue
        out.append(c)
        at_line_start = c == "\n" or (at_line_start and c in " \t")
        i += 1
    return "".join(out)


def strip_initializers(header):
    """The header without a constructor's member-initializer list (': a_(x), b_{y}')."""
    depth = 0
    for k, ch in enumerate(header):
        if ch in "([<":
            depth += 1
        elif ch in ")]>":
            depth -= 1
        elif ch == ":" and depth == 0:
            before, after = header[k - 1:k], header[k + 1:k + 2]
            if before != ":" and after != ":":
                return header[:k]
    return header


def opens_function(header):
    """Whether a brace preceded by `header` opens a function body."""
    header = strip_initializers(header.strip())
    header = re.sub(r"\s+", " ", header).strip()
    if "(" not in header or "=" in header.split("(")[0]:
        return False
    close = header.rfind(")")
    if close < 0 or not QUALIFIERS.match(header[close + 1:]):
        return False
    # The name before the parameter list that ends at `close`.
    depth = 0
    k = close
    while k >= 0:
        if header[k] == ")":
            depth += 1
        elif header[k] == "(":
            depth -= 1
            if depth == 0:
                break
        k -= 1
    name = re.search(r"([A-Za-z_][A-Za-z_0-9]*|operator\s*\S+|\])\s*$", header[:k])
    if not name:
        return False
    word = name.group(1)
    return word not in CONTROL and word != "]"


def functions(path):
    """(first line, length in lines, header) of every function in the file at `path`."""
    text = blank_comments_and_literals(path.read_text(encoding="utf-8", errors="replace"))
    found = []
    stack = []  # per open brace: (is_function, line, header)
    last_delimiter = 0
    line = 1
    for i, c in enumerate(text):
        if c == "\n":
            line += 1
        elif c == "{":
            header = text[last_delimiter:i]
            inside_function = any(entry[0] for entry in stack)
            is_function = not inside_function and opens_function(header)
            stack.append((is_function, line, " ".join(header.split())))
            last_delimiter = i + 1
        elif c == "}":
            if stack:
                is_function, start, header = stack.pop()
                if is_function:
                    found.append((start, line - start + 1, header))
            last_delimiter = i + 1
        elif c == ";":
            last_delimiter = i + 1
    return found


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max", type=int, default=100, help="longest function allowed [lines] (default 100)")
    parser.add_argument("--longest", action="store_true", help="also print the longest function")
    parser.add_argument("paths", nargs="+", help="folders (their *.cc and *.h) or files")
    args = parser.parse_args()
    files = []
    for name in args.paths:
        path = pathlib.Path(name)
        if path.is_dir():
            files += sorted(list(path.glob("*.cc")) + list(path.glob("*.h")))
        elif path.is_file():
            files.append(path)
        else:
            print(f"check_function_length: {name}: no such file or folder", file=sys.stderr)
            return 2
    too_long = []
    longest = None
    for path in files:
        for start, length, header in functions(path):
            entry = (length, f"{path}:{start}", header[-100:])
            if longest is None or length > longest[0]:
                longest = entry
            if length > args.max:
                too_long.append(entry)
    for length, where, header in sorted(too_long, reverse=True):
        print(f"{where}: {length} lines (more than {args.max}): {header}")
    if args.longest and longest:
        print(f"longest: {longest[1]}: {longest[0]} lines: {longest[2]}")
    if too_long:
        print(f"check_function_length: {len(too_long)} function(s) longer than {args.max} lines", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
