#!/usr/bin/env python3
"""Fails when a public header includes a third-party library glide wraps.

Usage: public_header_check.py SOURCE_ROOT FOLDER...

A public header is a .h file in one of the folders (searched recursively), except files
named *_internal.h and files under a folder named internal. Its <...> includes must be the
C++ standard library (a name without a dot or a slash, or a C header <c...>/<...intrin.h>
of the compiler), Eigen, fmt or nlohmann/json (the JSON type of model files and reports);
PCL, CGAL, Embree, libsvm, OpenCV, TBB, Highway or any other library stay in .cc files
and internal headers, and so do their types (a forward declaration such as
`struct svm_model;` is refused too). A public header must not include an internal header.
"""
import os
import re
import sys

INCLUDE = re.compile(r'^\s*#\s*include\s*([<"])([^>"]+)[>"]', re.M)
ALLOWED_PREFIXES = ('Eigen/', 'fmt/', 'nlohmann/')
# Types of the wrapped libraries: libsvm's C structs, PCL, CGAL, OpenCV, TBB, Highway, Embree.
THIRD_PARTY_TYPE = re.compile(r'\b(?:svm_(?:model|node|problem|parameter)\b|(?:pcl|CGAL|cv|tbb|hwy)::|RTC[A-Z]\w*)')
COMMENT = re.compile(r'//[^\n]*|/\*.*?\*/', re.S)


def is_internal(path):
    parts = path.replace(os.sep, '/').split('/')
    return parts[-1].endswith('_internal.h') or 'internal' in parts[:-1]


def allowed_system(name):
    if name.startswith(ALLOWED_PREFIXES):
        return True
    return '/' not in name and '.' not in name  # <vector>, <cstdint>, ...


def main(argv):
    if len(argv) < 3:
        print(__doc__)
        return 2
    root, folders = argv[1], argv[2:]
    bad = []
    checked = 0
    for folder in folders:
        for dirpath, _, files in os.walk(os.path.join(root, folder)):
            for name in sorted(files):
                path = os.path.join(dirpath, name)
                relative = os.path.relpath(path, root)
                if not name.endswith('.h') or is_internal(relative):
                    continue
                checked += 1
                with open(path, encoding='utf-8') as f:
                    text = f.read()
                for bracket, included in INCLUDE.findall(text):
                    if bracket == '<' and not allowed_system(included):
                        bad.append(f'{relative}: #include <{included}>: a third-party header in a public header')
                    elif bracket == '"' and is_internal(included):
                        bad.append(f'{relative}: #include "{included}": an internal header in a public header')
                for line_number, line in enumerate(COMMENT.sub(lambda m: re.sub(r'[^\n]', ' ', m.group(0)), text).splitlines(), 1):
                    if THIRD_PARTY_TYPE.search(line):
                        bad.append(f'{relative}:{line_number}: {line.strip()}: a third-party type in a public header')
    for line in bad:
        print(line)
    print(f'{checked} public headers in {", ".join(folders)}: {len(bad)} includes refused')
    return 1 if bad else 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
