"""The instruction-count benchmark's parsing and its split of a step into parts, on a small
cachegrind output file written here (valgrind itself is not needed)."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("instructions", ROOT / "python/benchmarks/instructions.py")
instructions = importlib.util.module_from_spec(spec)
spec.loader.exec_module(instructions)

CACHEGRIND = """\
desc: I1 cache:
cmd: fcr sweep
events: Ir
fl=???
fn=rapier3d::dynamics::solver::staged_island_solver::worker::run_worker
0 1000
fn=<rand_distr::normal::StandardNormal as rand::distr::distribution::Distribution<f64>>::sample
0 200
fn=parry3d::query::gjk::gjk::closest_points
0 30
fl=/work/main/sim/src/sensors.rs
fn=fcr_sim::sensors::Imu::sense
12 40
fi=/root/.cargo/registry/src/nalgebra-0.35.0/src/geometry/quaternion.rs
80 5
fe=/work/main/sim/src/sensors.rs
13 2
fl=./math/../sysdeps/ieee754/dbl-64/e_log.c
fn=__ieee754_log_fma
0 7
fl=./math/../sysdeps/ieee754/dbl-64/e_atan2.c
fn=__ieee754_atan2_fma
0 11
fl=./malloc/./malloc/malloc.c
fn=_int_malloc
0 3
fl=???
fn=__rustc::__rust_alloc
0 1
fn=fcr::reach::FreeState::of
0 9
summary: 1308
"""


def test_counts_split_each_function_into_its_part(tmp_path):
    out = tmp_path / "cg.out"
    out.write_text(CACHEGRIND)
    c = instructions.counts(str(out))
    # Inlined library code (fi=/fe=) counts in the function it was inlined into.
    assert dict(c) == {"rapier": 1000, "noise": 207, "parry": 30, "rest": 56, "libm": 11, "memory": 4}
    assert sum(c.values()) == 1308


def test_a_function_of_the_project_named_like_memory_is_the_rest():
    assert instructions.part("fcr::reach::free_state", "/work/main/src/reach.rs") == "rest"
    assert instructions.part("fcr_sim::world::World::apply", "???") == "rest"
    assert instructions.part("fcr_sim::rng::ziggurat::outside_the_layer", "???") == "noise"
    assert instructions.part("memcpy", "./string/../sysdeps/x86_64/multiarch/memmove-vec-unaligned-erms.S") == "memory"


CACHES = """\
events: Ir I1mr ILmr Dr D1mr DLmr Dw D1mw DLmw
fl=???
fn=rapier3d::pipeline::physics_world::PhysicsWorld::step
0 500 20 1 100 4 0 50 6 2
fl=/work/main/sim/src/world.rs
fn=fcr_sim::world::World::apply
10 300 7
11 40 1 0 12 3 1 9 2
summary: 840 28 1
"""


def test_cache_misses_are_summed_by_their_columns_and_a_short_line_ends_in_zeros(tmp_path):
    out = tmp_path / "cg.out"
    out.write_text(CACHES)
    assert dict(instructions.counts(str(out))) == {"rapier": 500, "rest": 340}
    assert dict(instructions.counts(str(out), ("I1mr",))) == {"rapier": 20, "rest": 8}
    assert dict(instructions.counts(str(out), ("D1mr", "D1mw"))) == {"rapier": 10, "rest": 5}
    assert dict(instructions.counts(str(out), ("ILmr", "DLmr", "DLmw"))) == {"rapier": 3, "rest": 1}
