"""The four ROS packages build with colcon: each declares the sibling packages it imports, the
dependency graph has no cycle, and each has its ament_python marker and entry points."""
from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import networkx as nx

from ros_graph import ROOT

SRC = ROOT / "ros2_ws" / "src"
PACKAGES = sorted(p.name for p in SRC.iterdir() if (p / "package.xml").exists())


def declared(package: str) -> set[str]:
    root = ET.parse(SRC / package / "package.xml").getroot()
    assert root.get("format") == "3"
    return {e.text for e in root if e.tag in ("depend", "exec_depend", "build_depend")}


def imported_siblings(package: str) -> set[str]:
    pattern = re.compile(r"^\s*(?:from|import)\s+(" + "|".join(PACKAGES) + r")\b", re.M)
    found = set()
    for source in (SRC / package / package).rglob("*.py"):
        found.update(pattern.findall(source.read_text()))
    return found - {package}


def test_every_package_is_ament_python_with_a_marker() -> None:
    assert PACKAGES == ["drone_bridge", "ltl_parser_node", "ltl_planner_node", "osm_map_server"]
    for package in PACKAGES:
        assert (SRC / package / "resource" / package).exists()
        assert "ament_python" in (SRC / package / "package.xml").read_text()
        assert "console_scripts" in (SRC / package / "setup.py").read_text()


def test_sibling_imports_are_declared_and_acyclic() -> None:
    graph = nx.DiGraph()
    for package in PACKAGES:
        graph.add_node(package)
        missing = imported_siblings(package) - declared(package)
        assert not missing, f"{package} imports {sorted(missing)} without declaring them"
        graph.add_edges_from((package, dep) for dep in declared(package) if dep in PACKAGES)
    assert nx.is_directed_acyclic_graph(graph), list(nx.simple_cycles(graph))
