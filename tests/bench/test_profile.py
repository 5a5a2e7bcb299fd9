"""bench_profile's attribution of perf samples to the parts of a step (issue 25's profile)."""

from __future__ import annotations

from bench import bench_profile as bp


def test_native_and_liggghts_functions_land_in_their_parts() -> None:
    cases = {
        "rubble::(anonymous namespace)::dispatch<double> (rubble-liggghts)": "bonds: batch",
        "rubble::contact_block_avx512 (rubble-liggghts)": "bonds: contacts of bonded pairs",
        "rubble::(anonymous namespace)::sum<double, 1> (rubble-liggghts)": "bonds: per-atom sums",
        "rubble::WaterDrag::compute (rubble-liggghts)": "buoyancy and drag",
        "rubble::FixRubbleGuard::check (rubble-liggghts)": "bonds: lists, sync, outputs, guards",
        "LAMMPS_NS::FixWallGran::post_force_mesh (libliggghts.so.3.8.0)": "cone mesh and walls",
        "LIGGGHTS::PairStyles::Granular<X>::compute_force (libliggghts.so.3.8.0)": "granular pair",
        "LAMMPS_NS::Neighbor::check_distance (libliggghts.so.3.8.0)": "neighbour lists",
        "PMPI_Allreduce (libmpi.so.40.30.4)": "communication and MPI",
        "LAMMPS_NS::Modify::post_force (libliggghts.so.3.8.0)": "other LIGGGHTS",
    }
    for symbol, part in cases.items():
        assert bp.part_of(symbol).startswith(part), (symbol, bp.part_of(symbol))
