//! The batch against its parts: a batched step equals stepping each simulation alone, bit
//! for bit (autoreset included), bad actions change nothing, snapshots replay exactly.

use std::sync::Arc;

use terrain_sim::terrain::{generate, TerrainConfig};
use terrain_sim::{Event, Heightfield, Observation, Sim, SimConfig, SimError};
use vec_sim::{BatchError, BatchObservation, VecSim};

/// A small rough map (30 m), so building and stepping stay quick.
fn terrain() -> Arc<Heightfield> {
    let cfg = TerrainConfig {
        size: 30.0,
        cell_size: 0.25,
        difficulty: 0.6,
        walls: Vec::new(),
    };
    Arc::new(generate(3, &cfg).unwrap())
}

/// Noisy sensors, so each slot's own noise streams are part of what must match.
fn config() -> SimConfig {
    let mut cfg = SimConfig::default();
    cfg.lidar.noise_std = 0.01;
    cfg.max_steps = 400;
    cfg
}

/// Start, goals, sensor seed and step limit of slot `i`: slot 1 times out after 7 steps.
fn route(i: usize) -> ([f32; 3], Vec<[f32; 2]>, u64, Option<u64>) {
    let x = -6.0 + 5.0 * i as f32;
    let limit = if i == 1 { Some(7) } else { None };
    (
        [x, -8.0, 1.2],
        vec![[x, 8.0], [0.0, 10.0]],
        40 + i as u64,
        limit,
    )
}

fn batch(n: usize, terrain: &Arc<Heightfield>) -> VecSim {
    let mut vec = VecSim::new(n, config(), 0).unwrap();
    for i in 0..n {
        let (start, goals, seed, limit) = route(i);
        vec.set(i, terrain.clone(), start, goals, seed, limit)
            .unwrap();
    }
    vec
}

/// Slot `i` built alone, as the batch builds it.
fn alone(vec: &VecSim, i: usize, terrain: &Arc<Heightfield>) -> Sim {
    let (start, goals, seed, limit) = route(i);
    Sim::new(terrain.clone(), start, goals, vec.slot_config(seed, limit)).unwrap()
}

/// A weave that differs per simulation and step.
fn action(i: usize, k: usize) -> [f32; 2] {
    [1.2 - 0.3 * i as f32, 0.8 * ((k + 3 * i) as f32 * 0.4).sin()]
}

/// Observation `i` of a batch, as a single simulation's.
fn part(b: &BatchObservation, i: usize) -> Observation {
    let frame = 3 * b.height * b.width;
    Observation {
        camera: b.camera[i * frame..(i + 1) * frame].to_vec(),
        lidar: b.lidar[i * b.rays..(i + 1) * b.rays].to_vec(),
        imu: b.imu[i * 6..(i + 1) * 6].try_into().unwrap(),
        goal: b.goal[i * 2..(i + 1) * 2].try_into().unwrap(),
        proprio: b.proprio[i * 4..(i + 1) * 4].try_into().unwrap(),
    }
}

/// The observation as bits: NaN-safe and exact.
fn bits(o: &Observation) -> (Vec<u8>, Vec<u32>) {
    let floats = o
        .lidar
        .iter()
        .chain(&o.imu)
        .chain(&o.goal)
        .chain(&o.proprio);
    (o.camera.clone(), floats.map(|v| v.to_bits()).collect())
}

fn state_bits(sim: &Sim) -> Vec<u32> {
    let s = sim.state();
    let all = s
        .position
        .iter()
        .chain(&s.quaternion)
        .chain(&s.lin_vel_body);
    all.chain(&s.ang_vel_body).map(|v| v.to_bits()).collect()
}

#[test]
fn a_batched_step_equals_stepping_each_simulation_alone_bit_for_bit() {
    let terrain = terrain();
    let n = 3;
    let mut vec = batch(n, &terrain);
    let mut singles: Vec<Sim> = (0..n).map(|i| alone(&vec, i, &terrain)).collect();
    let first = vec.observe().unwrap();
    for (i, sim) in singles.iter_mut().enumerate() {
        assert_eq!(
            bits(&part(&first, i)),
            bits(&sim.observe().unwrap()),
            "sim {i}"
        );
    }
    let mut ended = vec![false; n];
    let mut resets = 0;
    for k in 0..20 {
        let actions: Vec<[f32; 2]> = (0..n).map(|i| action(i, k)).collect();
        let (obs, events) = vec.step(&actions).unwrap();
        for (i, sim) in singles.iter_mut().enumerate() {
            // Next-step autoreset: the step after an episode ends starts it afresh.
            let event = if ended[i] {
                *sim = alone(&vec, i, &terrain);
                resets += 1;
                Event::Running
            } else {
                sim.step(actions[i]).unwrap()
            };
            ended[i] = event.is_terminal() || event == Event::Timeout;
            assert_eq!(events[i], event, "sim {i}, step {k}");
            assert_eq!(
                bits(&part(&obs, i)),
                bits(&sim.observe().unwrap()),
                "sim {i}, step {k}"
            );
            assert_eq!(
                state_bits(vec.sim(i).unwrap()),
                state_bits(sim),
                "sim {i}, step {k}"
            );
        }
    }
    assert!(
        resets >= 2,
        "slot 1 times out every 8 steps: {resets} resets"
    );
    let info = vec.infos().unwrap();
    for (i, sim) in singles.iter().enumerate() {
        let s = sim.state();
        assert_eq!(info.pose[6 * i..6 * i + 3], s.position);
        assert_eq!(info.waypoint_index[i], sim.waypoint_index());
    }
}

#[test]
fn a_bad_action_fails_the_batch_before_any_simulation_steps() {
    let terrain = terrain();
    let mut vec = batch(3, &terrain);
    vec.step(&[[0.5, 0.0]; 3]).unwrap();
    let before: Vec<Vec<u32>> = (0..3).map(|i| state_bits(vec.sim(i).unwrap())).collect();
    let err = vec
        .step(&[[0.5, 0.0], [0.5, 0.0], [f32::NAN, 0.0]])
        .unwrap_err();
    assert!(
        matches!(
            err,
            BatchError::Action {
                index: 2,
                source: SimError::NonFiniteAction { .. }
            }
        ),
        "{err:?}"
    );
    assert!(
        err.to_string()
            .starts_with("actions[2]: action (v, omega) is not finite"),
        "{err}"
    );
    let err = vec.step(&[[0.5, 0.0]; 2]).unwrap_err();
    assert_eq!(err, BatchError::ActionCount { n: 3, got: 2 });
    assert!(err.to_string().contains("shape (3, 2)"), "{err}");
    let after: Vec<Vec<u32>> = (0..3).map(|i| state_bits(vec.sim(i).unwrap())).collect();
    assert_eq!(before, after, "no simulation stepped");
    assert!(vec.step(&[[0.5, 0.0]; 3]).is_ok(), "the batch steps on");
}

#[test]
fn snapshot_and_restore_through_the_batch_replay_exactly() {
    let terrain = terrain();
    let n = 2;
    let mut vec = batch(n, &terrain);
    let act = |k: usize| -> Vec<[f32; 2]> { (0..n).map(|i| action(i, k)).collect() };
    for k in 0..3 {
        vec.step(&act(k)).unwrap();
    }
    let snaps: Vec<_> = (0..n).map(|i| vec.snapshot(i).unwrap()).collect();
    // Six steps: slot 1 times out at its 7th and resets on the 8th, inside the replay.
    let first: Vec<_> = (3..9).map(|k| vec.step(&act(k)).unwrap()).collect();
    for (i, snap) in snaps.iter().enumerate() {
        vec.restore(i, snap).unwrap();
    }
    let again: Vec<_> = (3..9).map(|k| vec.step(&act(k)).unwrap()).collect();
    assert!(first.iter().any(|(_, e)| e[1] == Event::Timeout));
    for (k, ((o1, e1), (o2, e2))) in first.iter().zip(&again).enumerate() {
        assert_eq!(e1, e2, "step {k}");
        for i in 0..n {
            assert_eq!(bits(&part(o1, i)), bits(&part(o2, i)), "sim {i}, step {k}");
        }
    }
}

#[test]
fn bad_indices_unset_slots_and_bad_settings_are_errors() {
    let terrain = terrain();
    let mut vec = VecSim::new(2, config(), 0).unwrap();
    let (start, goals, seed, _) = route(0);
    vec.set(0, terrain.clone(), start, goals.clone(), seed, None)
        .unwrap();
    assert_eq!(vec.observe().unwrap_err(), BatchError::Unset(1));
    assert_eq!(vec.step(&[[0.0; 2]; 2]).unwrap_err(), BatchError::Unset(1));
    assert_eq!(vec.sim(1).err(), Some(BatchError::Unset(1)));
    let err = vec
        .set(2, terrain.clone(), start, goals.clone(), seed, None)
        .unwrap_err();
    assert_eq!(err, BatchError::Index { index: 2, n: 2 });
    let err = vec
        .set(1, terrain.clone(), [99.0, 0.0, 0.0], goals, seed, None)
        .unwrap_err();
    assert!(matches!(err, BatchError::Sim { index: 1, .. }), "{err:?}");
    for (n, spin) in [(0, 0), (4097, 0), (1, 100_001)] {
        let err = VecSim::new(n, config(), spin).err().unwrap();
        assert!(matches!(err, BatchError::Config { .. }), "{err:?}");
    }
    let bad = SimConfig {
        reach_radius: -1.0,
        ..config()
    };
    assert!(matches!(
        VecSim::new(1, bad, 0),
        Err(BatchError::Core(SimError::Config {
            field: "reach_radius",
            ..
        }))
    ));
}

#[test]
fn spinning_workers_change_nothing_but_the_timing() {
    let terrain = terrain();
    let mut quiet = batch(3, &terrain);
    let mut spinning = VecSim::new(3, config(), 500).unwrap();
    for i in 0..3 {
        let (start, goals, seed, limit) = route(i);
        spinning
            .set(i, terrain.clone(), start, goals, seed, limit)
            .unwrap();
    }
    for k in 0..5 {
        let actions: Vec<[f32; 2]> = (0..3).map(|i| action(i, k)).collect();
        assert_eq!(
            quiet.step(&actions).unwrap(),
            spinning.step(&actions).unwrap()
        );
    }
}

#[test]
fn a_paused_simulation_stands_still_reads_zeros_and_leaves_the_others_unchanged() {
    let terrain = terrain();
    let n = 3;
    let mut vec = batch(n, &terrain);
    let mut singles: Vec<Sim> = (0..n).map(|i| alone(&vec, i, &terrain)).collect();
    for k in 0..3 {
        let actions: Vec<[f32; 2]> = (0..n).map(|i| action(i, k)).collect();
        vec.step(&actions).unwrap();
        for (i, sim) in singles.iter_mut().enumerate() {
            sim.step(actions[i]).unwrap();
        }
    }
    vec.pause(2).unwrap();
    assert!(vec.is_paused(2).unwrap() && !vec.is_paused(0).unwrap());
    let frozen = state_bits(vec.sim(2).unwrap());
    for k in 3..9 {
        let actions: Vec<[f32; 2]> = (0..n).map(|i| action(i, k)).collect();
        let (obs, events) = vec.step(&actions).unwrap();
        assert_eq!(events[2], Event::Running, "step {k}");
        let paused = part(&obs, 2);
        assert!(paused.camera.iter().all(|&c| c == 0) && paused.lidar.iter().all(|&r| r == 0.0));
        assert_eq!(paused.proprio, [0.0; 4], "step {k}");
        assert_eq!(state_bits(vec.sim(2).unwrap()), frozen, "step {k}");
        // Slot 0 never ends in these steps, so it matches its lone twin step for step.
        let event = singles[0].step(actions[0]).unwrap();
        assert_eq!(events[0], event, "step {k}");
        assert_eq!(bits(&part(&obs, 0)), bits(&singles[0].observe().unwrap()));
        assert_eq!(state_bits(vec.sim(0).unwrap()), state_bits(&singles[0]));
    }
    // Setting the slot again un-pauses it, as a fresh simulation.
    let (start, goals, seed, limit) = route(2);
    vec.set(2, terrain.clone(), start, goals, seed, limit)
        .unwrap();
    assert!(!vec.is_paused(2).unwrap());
    let mut fresh = alone(&vec, 2, &terrain);
    assert_eq!(
        bits(&part(&vec.observe().unwrap(), 2)),
        bits(&fresh.observe().unwrap())
    );
    assert_eq!(
        vec.pause(5).unwrap_err(),
        BatchError::Index { index: 5, n: 3 }
    );
}

#[test]
fn a_batch_on_the_calling_thread_alone_equals_the_parallel_one_bit_for_bit() {
    let terrain = terrain();
    let n = 4;
    let mut parallel = batch(n, &terrain);
    let mut alone = batch(n, &terrain);
    alone.set_threads(1);
    assert_eq!((parallel.threads(), alone.threads()), (0, 1));
    for k in 0..12 {
        let actions: Vec<[f32; 2]> = (0..n).map(|i| action(i, k)).collect();
        let (o1, e1) = parallel.step(&actions).unwrap();
        let (o2, e2) = alone.step(&actions).unwrap();
        assert_eq!(e1, e2, "step {k}");
        for i in 0..n {
            assert_eq!(
                bits(&part(&o1, i)),
                bits(&part(&o2, i)),
                "sim {i}, step {k}"
            );
        }
    }
}
