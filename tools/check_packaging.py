#!/usr/bin/python3
"""Checks that MARVIS is a well-formed set of catkin packages (issue 15), each check a test
case in a JUnit file that tools/test_summary.sh counts:

  deps           every dependency in the package.xml files resolves to a Debian package
                 (Debian's rosdep rules, tools/rosdep/marvis.yaml for system libraries) and
                 tools/debian-packages.txt lists exactly those, plus the tools section
                 (--write rewrites the package.xml section)
  lint           catkin_lint reports no error and no warning (offline rosdep database)
  catkin-build   the workspace builds with catkin-tools' isolated `catkin build`
  install        tools/check_install.sh: an install space, a downstream package built
                 against it alone, and demo.launch run from it

Usage: tools/check_packaging.py [--junit-dir DIR] [--write] CHECK...
"""
import argparse
import glob
import os
import pathlib
import subprocess
import sys
import textwrap
import time
import xml.etree.ElementTree as ET

import yaml

TOP = pathlib.Path(__file__).resolve().parent.parent
PACKAGES_FILE = TOP / "tools" / "debian-packages.txt"
OUR_RULES = TOP / "tools" / "rosdep" / "marvis.yaml"
DEBIAN_RULES = pathlib.Path("/usr/share/python3-rosdep2/debian.yaml")
DERIVED_HEADER = "## from the package.xml files"
TOOLS_HEADER = "## tools"
DEPEND_TAGS = {"depend", "build_depend", "build_export_depend", "exec_depend", "test_depend",
               "buildtool_depend", "buildtool_export_depend", "doc_depend"}


def workspace_packages():
    """{name: {dependency key: set of tags}} of every package under src/."""
    packages = {}
    for path in sorted(glob.glob(str(TOP / "src" / "*" / "package.xml"))):
        root = ET.parse(path).getroot()
        deps = {}
        for element in root:
            if element.tag in DEPEND_TAGS:
                deps.setdefault(element.text.strip(), set()).add(element.tag)
        packages[root.findtext("name").strip()] = deps
    return packages


def rosdep_rules():
    rules = {}
    for path in (DEBIAN_RULES, OUR_RULES):
        with open(path) as f:
            for key, rule in (yaml.safe_load(f) or {}).items():
                if isinstance(rule, dict) and "debian" in rule:
                    rules[key] = list(rule["debian"])
    return rules


def derived_debian_packages():
    """The Debian packages the package.xml files ask for, and the keys no rule resolves."""
    packages = workspace_packages()
    rules = rosdep_rules()
    debs, unresolved = set(), []
    for name, deps in packages.items():
        for key in deps:
            if key in packages:
                continue
            if key not in rules:
                unresolved.append(f"{name}: '{key}'")
            else:
                debs.update(rules[key])
    return debs, unresolved


def listed_packages():
    """(packages in the package.xml section, packages in the tools section) of the list."""
    sections = {DERIVED_HEADER: set(), TOOLS_HEADER: set()}
    current = None
    for line in PACKAGES_FILE.read_text().splitlines():
        if line.strip() in sections:
            current = line.strip()
            continue
        if not line.strip() or line.startswith("#"):
            continue
        if current is None:
            raise ValueError(f"{PACKAGES_FILE}: '{line}' is before '{DERIVED_HEADER}' or '{TOOLS_HEADER}'")
        sections[current].update(line.split())
    return sections[DERIVED_HEADER], sections[TOOLS_HEADER]


def write_derived(debs):
    lines = PACKAGES_FILE.read_text().splitlines()
    start = lines.index(DERIVED_HEADER)
    end = next(i for i in range(start + 1, len(lines)) if lines[i].startswith("## "))
    body = textwrap.wrap(" ".join(sorted(debs)), width=100, break_on_hyphens=False)
    PACKAGES_FILE.write_text("\n".join(lines[:start + 1] + body + lines[end:]) + "\n")


def check_deps(write):
    debs, unresolved = derived_debian_packages()
    problems = [f"no rosdep rule (Debian's or tools/rosdep/marvis.yaml) for {u}" for u in unresolved]
    if write and not unresolved:
        write_derived(debs)
    listed, tools = listed_packages()
    missing = sorted(debs - listed)
    extra = sorted(listed - debs)
    if missing:
        problems.append("package.xml dependencies that tools/debian-packages.txt does not list: " + " ".join(missing))
    if extra:
        problems.append("listed under '" + DERIVED_HEADER + "' but no package.xml asks for them "
                        "(move them to '" + TOOLS_HEADER + "' or drop them): " + " ".join(extra))
    both = sorted(listed & tools)
    if both:
        problems.append("listed in both sections: " + " ".join(both))
    if problems:
        problems.append("tools/check_packaging.py --write deps rewrites the package.xml section")
    summary = f"{len(debs)} Debian packages from {len(workspace_packages())} package.xml files, {len(tools)} tools"
    return problems, summary


def rosdep_env():
    """An environment whose rosdep database holds Debian's rules and ours, made offline."""
    home = TOP / "build" / "rosdep"
    sources = home / "sources.list.d"
    sources.mkdir(parents=True, exist_ok=True)
    (sources / "10-marvis.list").write_text(
        f"yaml file://{DEBIAN_RULES} debian\nyaml file://{OUR_RULES} debian\n")
    index = home / "index-v4.yaml"
    index.write_text("type: index\nversion: 4\ndistributions: {}\n")  # no rosdistro: no network
    env = dict(os.environ, ROS_HOME=str(home), ROSDEP_SOURCE_PATH=str(sources),
               ROSDISTRO_INDEX_URL=f"file://{index}", PATH="/usr/bin:/bin:" + os.environ.get("PATH", ""))
    update = subprocess.run(["rosdep", "update"], env=env, capture_output=True, text=True)
    if update.returncode != 0:
        raise RuntimeError("rosdep update (offline) failed:\n" + update.stdout + update.stderr)
    return env


def check_lint():
    env = rosdep_env()
    # "debian": the distribution the offline index adds (Debian's ROS is no named ROS release).
    run = subprocess.run(["catkin_lint", "-W1", "--strict", "--rosdistro", "debian", str(TOP / "src")], env=env,
                         capture_output=True, text=True)
    report = (run.stdout + run.stderr).strip()
    problems = [line for line in report.splitlines() if ": error:" in line or ": warning:" in line]
    if "unknown dependencies will be ignored" in report:  # it could not check the rosdep keys
        problems.append("catkin_lint could not use the rosdep database: " + report)
    if run.returncode != 0 and not problems:
        problems.append(report or f"catkin_lint exited with {run.returncode}")
    return problems, "catkin_lint -W1 --strict: " + (report.splitlines()[-1] if report else "clean")


def run_script(script, *args):
    log = TOP / "build" / "logs" / (pathlib.Path(script).stem + ".log")
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "w") as out:
        rc = subprocess.call([str(TOP / "tools" / script), *args], stdout=out, stderr=subprocess.STDOUT)
    tail = log.read_text().splitlines()[-25:]
    if rc != 0:
        return [f"{script} failed (exit {rc}); the end of {log}:"] + tail, ""
    return [], tail[-1] if tail else ""


CHECKS = {
    "deps": lambda a: check_deps(a.write),
    "lint": lambda a: check_lint(),
    "catkin-build": lambda a: run_script("check_catkin_build.sh"),
    "install": lambda a: run_script("check_install.sh"),
}


def write_junit(directory, name, seconds, problems):
    directory.mkdir(parents=True, exist_ok=True)
    suite = ET.Element("testsuite", name="marvis_packaging", tests="1", failures=str(int(bool(problems))))
    case = ET.SubElement(suite, "testcase", classname="marvis_packaging", name=name.replace("-", "_"),
                         time=f"{seconds:.1f}")
    if problems:
        failure = ET.SubElement(case, "failure", message=problems[0][:300])
        failure.text = "\n".join(problems)
    ET.ElementTree(suite).write(directory / f"packaging-{name}.xml", encoding="utf-8", xml_declaration=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checks", nargs="+", choices=sorted(CHECKS))
    parser.add_argument("--junit-dir", type=pathlib.Path)
    parser.add_argument("--write", action="store_true", help="deps: rewrite the package.xml section")
    args = parser.parse_args()
    failed = 0
    for name in args.checks:
        start = time.time()
        try:
            problems, summary = CHECKS[name](args)
        except Exception as error:  # a check that cannot run is a failed check
            problems, summary = [f"{type(error).__name__}: {error}"], ""
        seconds = time.time() - start
        print(f"packaging {name}: {'FAILED' if problems else 'ok'} ({seconds:.0f} s) {summary}")
        for line in problems:
            print("  " + line)
        if args.junit_dir:
            write_junit(args.junit_dir, name, seconds, problems)
        failed += bool(problems)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
