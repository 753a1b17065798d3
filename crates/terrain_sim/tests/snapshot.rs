//! Snapshot/restore and determinism: bit-exact replay, flat memory, same start → same run.

use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use terrain_sim::terrain::{generate, TerrainConfig};
use terrain_sim::{Heightfield, PhysicsEvent, RobotState, World, WorldConfig};

/// Every float of a state as raw bits, so `-0.0 != 0.0` and NaN payloads count.
fn bits(s: &RobotState) -> Vec<u64> {
    let mut out: Vec<u64> = s
        .position
        .iter()
        .chain(&s.quaternion)
        .chain(&s.rpy)
        .chain(&s.lin_vel_body)
        .chain(&s.ang_vel_body)
        .chain(&s.wheel_speeds)
        .map(|v| v.to_bits() as u64)
        .collect();
    out.extend(s.wheels_in_contact.iter().map(|&b| b as u64));
    out.push(s.step);
    out.push(s.time.to_bits());
    out
}

/// Everything observable after a step, as bits: state, IMU, chassis pose, wheel poses, event.
fn observe(w: &World, ev: PhysicsEvent) -> Vec<u64> {
    let mut out = bits(&w.state());
    let (g, a) = w.imu_mean();
    out.extend(g.iter().chain(&a).map(|v| v.to_bits() as u64));
    out.extend(w.last_action().map(|v| v.to_bits() as u64));
    for p in w.wheel_poses() {
        let t = p.translation;
        let q = p.rotation;
        out.extend([t.x, t.y, t.z, q.x, q.y, q.z, q.w].map(|v| v.to_bits() as u64));
    }
    out.push(ev as u64);
    out
}

fn bumpy() -> Arc<Heightfield> {
    let cfg = TerrainConfig {
        size: 30.0,
        cell_size: 0.25,
        difficulty: 1.0,
        walls: Vec::new(),
    };
    Arc::new(generate(7, &cfg).unwrap())
}

fn random_actions(seed: u64, n: usize) -> Vec<[f32; 2]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| [rng.random_range(-2.2..2.2), rng.random_range(-2.2..2.2)])
        .collect()
}

/// Snapshot at t, run 50 steps, restore, run the same 50 steps: identical bits, every step.
/// Done on bumpy terrain under random driving (contact-dense) and at several snapshot times.
#[test]
fn restore_then_step_replays_bit_for_bit() {
    let terrain = bumpy();
    let mut w = World::new(terrain, WorldConfig::default(), [0.0, 0.0, 0.3]).unwrap();
    let actions = random_actions(1, 600);
    let mut t = 0;
    // Snapshot after 0, then 1, 37, 70 and 130 more steps (each followed by 50 steps).
    for wait in [0usize, 1, 37, 70, 130] {
        for _ in 0..wait {
            w.step(actions[t]).unwrap();
            t += 1;
        }
        let snap = w.snapshot();
        let first: Vec<Vec<u64>> = (0..50)
            .map(|k| {
                let ev = w.step(actions[t + k]).unwrap();
                observe(&w, ev)
            })
            .collect();
        w.restore(&snap);
        assert_eq!(w.state().step, t as u64);
        for (k, expected) in first.iter().enumerate() {
            let ev = w.step(actions[t + k]).unwrap();
            assert_eq!(
                &observe(&w, ev),
                expected,
                "snapshot at {t}, step {k} after restore"
            );
        }
        t += 50;
    }
}

/// Restoring a snapshot many times (and restoring into a second world) replays each time.
#[test]
fn a_snapshot_restores_repeatedly_and_into_another_world() {
    let terrain = bumpy();
    let mut a = World::new(terrain.clone(), WorldConfig::default(), [1.0, -2.0, 1.0]).unwrap();
    let actions = random_actions(2, 80);
    for act in &actions[..30] {
        a.step(*act).unwrap();
    }
    let snap = a.snapshot();
    let run = |w: &mut World| -> Vec<Vec<u64>> {
        actions[30..]
            .iter()
            .map(|act| {
                let ev = w.step(*act).unwrap();
                observe(w, ev)
            })
            .collect()
    };
    let reference = run(&mut a);
    for _ in 0..3 {
        a.restore(&snap);
        assert_eq!(run(&mut a), reference);
    }
    let mut b = World::new(terrain, WorldConfig::default(), [5.0, 5.0, 0.0]).unwrap();
    b.restore(&snap);
    assert_eq!(run(&mut b), reference);
}

/// The same terrain, config, start and actions give the same trajectory bit for bit.
#[test]
fn same_start_same_trajectory() {
    let terrain = bumpy();
    let actions = random_actions(3, 200);
    let run = || {
        let mut w = World::new(terrain.clone(), WorldConfig::default(), [-3.0, 2.0, -0.5]).unwrap();
        actions
            .iter()
            .map(|a| {
                let ev = w.step(*a).unwrap();
                observe(&w, ev)
            })
            .collect::<Vec<_>>()
    };
    let (r1, r2) = (run(), run());
    assert_eq!(r1, r2);
    // And the run is not trivially constant: the robot went somewhere.
    let w0 = World::new(terrain.clone(), WorldConfig::default(), [-3.0, 2.0, -0.5]).unwrap();
    assert_ne!(bits(&w0.state())[..3], r1.last().unwrap()[..3]);
}

/// Resident set size in pages (second field of /proc/self/statm).
fn resident_pages() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/statm").ok()?;
    s.split_whitespace().nth(1)?.parse().ok()
}

/// 10K snapshot/restore cycles (with a step in between, so restores do real work) leave
/// resident memory flat: growth from cycle 1K to 10K under 2 MiB.
#[test]
fn ten_thousand_snapshot_restores_leave_memory_flat() {
    let terrain = bumpy();
    let mut w = World::new(terrain, WorldConfig::default(), [0.0, 0.0, 0.0]).unwrap();
    for _ in 0..5 {
        w.step([1.0, 0.3]).unwrap();
    }
    let page = 4096u64;
    let mut baseline = None;
    for i in 0..10_000 {
        let snap = w.snapshot();
        if i % 10 == 0 {
            w.step([1.0, 0.3]).unwrap();
        }
        w.restore(&snap);
        if i == 1_000 {
            baseline = resident_pages();
        }
    }
    if let (Some(before), Some(after)) = (baseline, resident_pages()) {
        let growth = after.saturating_sub(before) * page;
        eprintln!(
            "10K snapshot/restores: resident {} KiB at cycle 1K, {} KiB at 10K",
            before * page / 1024,
            after * page / 1024
        );
        assert!(
            growth < 2 << 20,
            "resident memory grew by {growth} bytes over 9K cycles"
        );
    }
}
