#!/usr/bin/env python3
"""Fails when a function in the given C++ files is longer than a limit.

Usage: function_length_check.py MAX_LINES FILE...

Comments, string and character literals and preprocessor lines are blanked first. Then a
brace opened outside any function starts a function body when the text before it (since
the last ';', '{' or '}') holds a ')' and is not a namespace, class, struct, enum or union
head (those are walked into) nor an initialiser ('=' after the last ')'). A function's
length counts its lines from the first line of its signature to its closing brace; lambdas
and local classes count towards the function they are in.
"""
import re
import sys

LITERAL_OR_COMMENT = re.compile(
    r'//[^\n]*|/\*.*?\*/|R"(?P<d>[^(]*)\(.*?\)(?P=d)"|"(?:\\.|[^"\\\n])*"|\'(?:\\.|[^\'\\\n])*\'', re.S)
PREPROCESSOR = re.compile(r'^[ \t]*#[^\n]*', re.M)
SCOPE_HEAD = re.compile(r'^\s*(?:template\s*<[^{]*>\s*)?(?:namespace|class|struct|enum|union)\b|\bextern\s*$')


def blank(match):
    return re.sub(r'[^\n]', ' ', match.group(0))


def is_function_head(head):
    if ')' not in head or SCOPE_HEAD.search(head):
        return False
    return '=' not in head[head.rindex(')'):]


def functions(text):
    """Yields (first line, last line, signature) of every function body in `text`."""
    text = PREPROCESSOR.sub(blank, LITERAL_OR_COMMENT.sub(blank, text))
    depth_in_function = 0  # braces open inside the current function, 0 outside any
    head_start = 0
    opened = None  # (position of the signature's start, signature)
    for pos, ch in enumerate(text):
        if depth_in_function:
            if ch == '{':
                depth_in_function += 1
            elif ch == '}':
                depth_in_function -= 1
                if depth_in_function == 0:
                    first, head = opened
                    yield text.count('\n', 0, first) + 1, text.count('\n', 0, pos) + 1, head
                    head_start = pos + 1
            continue
        if ch in ';}':
            head_start = pos + 1
        elif ch == '{':
            head = text[head_start:pos]
            if is_function_head(head):
                depth_in_function = 1
                first = head_start + len(head) - len(head.lstrip())
                opened = (first, ' '.join(head.split())[:100])
            else:
                head_start = pos + 1


def main(argv):
    if len(argv) < 3:
        print(__doc__)
        return 2
    limit = int(argv[1])
    failed = False
    longest = (0, '', '')
    for path in argv[2:]:
        with open(path, encoding='utf-8') as f:
            text = f.read()
        for first, last, head in functions(text):
            length = last - first + 1
            if length > longest[0]:
                longest = (length, f'{path}:{first}', head)
            if length > limit:
                print(f'{path}:{first}: {length} lines, more than {limit}: {head}')
                failed = True
    print(f'longest: {longest[0]} lines at {longest[1]}: {longest[2]}')
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
