"""The URDF is readable by a standard tool and carries the paper's Table 4."""
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

URDF = Path(__file__).resolve().parents[2] / "sim_ode" / "robot" / "ffm_arm.urdf"

# Table 4 of Al Ali and Zhu (2024), as printed: mass, (Ix, Iy, Iz) in the paper's link frames.
TABLE4 = {
    "base": (1700, (1434, 1434, 1735)),
    "link1": (5, (0.0292, 0.0292, 0.0063)),
    "link2": (5, (0.0292, 0.0292, 0.0063)),
    "link3": (50, (0.0625, 26.1, 26.1)),
    "link4": (10, (0.0125, 0.215, 0.215)),
    "link5": (50, (0.0625, 26.1, 26.1)),
    "link6": (5, (0.0063, 0.0292, 0.0292)),
}
LENGTHS = {"link1": 0.25, "link2": 0.2, "link3": 0.75, "link4": 0.2, "link5": 0.75, "link6": 0.2}


def test_check_urdf_accepts_the_model():
    assert shutil.which("check_urdf"), "check_urdf missing: `make deps` installs liburdfdom-tools"
    r = subprocess.run(["check_urdf", str(URDF)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Successfully Parsed XML" in r.stdout
    assert "root Link: base" in r.stdout


def test_masses_and_inertias_are_table_4():
    root = ET.parse(URDF).getroot()
    links = {l.get("name"): l for l in root.findall("link")}
    for name, (mass, moments) in TABLE4.items():
        inertial = links[name].find("inertial")
        assert float(inertial.find("mass").get("value")) == mass
        i = inertial.find("inertia")
        diag = [float(i.get(k)) for k in ("ixx", "iyy", "izz")]
        assert all(float(i.get(k)) == 0.0 for k in ("ixy", "ixz", "iyz"))
        assert sorted(diag) == sorted(moments), name
        if name != "base":
            # the small moment is about the long axis, which is the link frame's z (SPEC section 4)
            assert diag[2] == min(moments), name
            com = [float(x) for x in inertial.find("origin").get("xyz").split()]
            assert com == [0, 0, LENGTHS[name] / 2], name


def test_link_lengths_place_the_ee_at_the_paper_start():
    root = ET.parse(URDF).getroot()
    z = sum(float(j.find("origin").get("xyz").split()[2]) for j in root.findall("joint"))
    assert abs(z - 2.675) < 1e-12
