"""The four ROS packages build with colcon: each declares the sibling packages it imports, the
dependency graph has no cycle, each has its ament_python marker and entry points, and every
module it imports has a rosdep key in its package.xml, so `rosdep install` can bring it all."""
from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET

import networkx as nx
import yaml

from ros_graph import ROOT

SRC = ROOT / "ros2_ws" / "src"
PACKAGES = sorted(p.name for p in SRC.iterdir() if (p / "setup.py").exists())  # ament_python
INTERFACES = "drone_ltl_interfaces"  # the one ament_cmake package: rosidl messages and action
# Third-party imports -> their rosdep keys: rosdistro's own where it has one, else a pip key that
# ros2_ws/rosdep.yaml defines. ROS packages are their own keys.
ROSDEP_KEYS = {"numpy": "python3-numpy", "scipy": "python3-scipy", "networkx": "python3-networkx",
               "shapely": "python3-shapely", "yaml": "python3-yaml",
               "matplotlib": "python3-matplotlib", "osmium": "python3-pyosmium",
               "tqdm": "python3-tqdm", "torch": "python3-torch",
               "pyrosm": "python3-pyrosm-pip", "safetensors": "python3-safetensors-pip",
               "threadpoolctl": "python3-threadpoolctl-pip", "pymavlink": "python3-pymavlink-pip",
               "ltlf2dfa": "python3-ltlf2dfa-pip"}
ROS_PACKAGES = {"rclpy", "rcl_interfaces", "builtin_interfaces", "std_msgs", "nav_msgs",
                "geometry_msgs", "sensor_msgs", "visualization_msgs", "diagnostic_msgs",
                "std_srvs", "ament_index_python", INTERFACES}


def declared(package: str) -> set[str]:
    root = ET.parse(SRC / package / "package.xml").getroot()
    assert root.get("format") == "3"
    return {e.text for e in root if e.tag in ("depend", "exec_depend", "build_depend")}


def imported_modules(package: str) -> set[str]:
    """Top-level names of every absolute import in the package's sources (lazy ones too)."""
    found = set()
    for source in (SRC / package / package).rglob("*.py"):
        for node in ast.walk(ast.parse(source.read_text())):
            if isinstance(node, ast.Import):
                found.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                found.add(node.module.split(".")[0])
    return found


def imported_siblings(package: str) -> set[str]:
    return imported_modules(package) & set(PACKAGES) - {package}


def test_every_package_is_ament_python_with_a_marker() -> None:
    assert PACKAGES == ["drone_bridge", "ltl_parser_node", "ltl_planner_node", "osm_map_server"]
    assert sorted(p.name for p in SRC.iterdir() if (p / "package.xml").exists()) == \
        sorted([*PACKAGES, INTERFACES])
    interfaces = (SRC / INTERFACES / "package.xml").read_text()
    assert "ament_cmake" in interfaces and "rosidl_interface_packages" in interfaces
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


def third_party_imports(package: str) -> set[str]:
    return imported_modules(package) - set(sys.stdlib_module_names) - set(PACKAGES)


def test_every_import_has_a_rosdep_key_in_package_xml() -> None:
    for package in PACKAGES:
        imports = third_party_imports(package)
        unknown = imports - set(ROSDEP_KEYS) - ROS_PACKAGES
        assert not unknown, f"{package} imports {sorted(unknown)}: give each a rosdep key here"
        wanted = {ROSDEP_KEYS.get(module, module) for module in imports}
        missing = wanted - declared(package)
        assert not missing, f"{package}/package.xml lacks {sorted(missing)}"


def test_pip_keys_are_defined_at_the_pinned_versions() -> None:
    pins = dict(line.split("==") for line in (ROOT / "requirements.txt").read_text().splitlines()
                if "==" in line and not line.startswith("#"))
    rules = yaml.safe_load((ROOT / "ros2_ws" / "rosdep.yaml").read_text())
    pip_keys = {key for package in PACKAGES for key in declared(package) if key.endswith("-pip")}
    assert pip_keys == set(rules), "ros2_ws/rosdep.yaml must define exactly the pip keys used"
    for key, rule in rules.items():
        for system in ("debian", "ubuntu"):
            (requirement,) = rule[system]["pip"]["packages"]
            name, version = requirement.split("==")
            assert pins.get(name) == version, f"{key}: {requirement} but requirements.txt pins " \
                                              f"{name}=={pins.get(name)}"
