"""run.json's record of the machine: the CPU and the instruction sets results can depend on."""

from benchbin.run.machine import ISA_FLAGS, cpu_description, machine_info

CPUINFO = """processor\t: 0
vendor_id\t: AuthenticAMD
model name\t: AMD EPYC 9B14
flags\t\t: fpu sse sse2 sse4_2 avx avx2 fma bmi2
processor\t: 1
model name\t: another
flags\t\t: avx512f amx_bf16
"""


def test_cpu_model_and_isa_come_from_the_first_processor():
    model, isa = cpu_description(CPUINFO)
    assert model == "AMD EPYC 9B14"
    assert isa == ["sse4_2", "avx", "avx2", "fma"]  # in ISA_FLAGS order; bmi2 is not one of them


def test_intel_flags_with_native_bf16():
    model, isa = cpu_description(
        "model name : Intel(R) Xeon(R) Platinum 8480+\nflags : avx2 avx512f avx512_bf16 amx_bf16 amx_tile\n"
    )
    assert model.startswith("Intel") and {"avx512f", "avx512_bf16", "amx_bf16"} <= set(isa)
    assert all(f in ISA_FLAGS for f in isa)


def test_unreadable_cpuinfo_records_no_isa(tmp_path):
    info = machine_info(tmp_path / "missing")
    assert info["isa"] is None and info["arch"] and info["cores"] >= 1
