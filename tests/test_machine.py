"""Which machine a result came from (runs are bit-identical per machine, not across CPUs)."""

from __future__ import annotations

import json
import sys

from scppl.machine import cpu_model, machine_info

CPUINFO = """processor\t: 0
vendor_id\t: AuthenticAMD
model name\t: AMD EPYC 7B13
flags\t\t: fpu avx2

processor\t: 1
model name\t: AMD EPYC 7B13
"""


def test_the_cpu_model_is_the_first_model_name_of_cpuinfo() -> None:
    assert cpu_model(CPUINFO) == "AMD EPYC 7B13"


def test_without_a_model_name_the_platform_names_the_processor() -> None:
    import platform

    assert cpu_model("processor\t: 0\nmodel name\t:   \n") == (
        platform.processor() or platform.machine()
    )


def test_machine_info_is_json_and_names_torch_only_once_it_is_loaded() -> None:
    info = machine_info()
    json.dumps(info)
    assert info["cpu"] == cpu_model() and info["cores"] >= 1
    assert ("torch" in info) == ("torch" in sys.modules)
    if "torch" in sys.modules:
        assert info["torch"] == sys.modules["torch"].__version__
