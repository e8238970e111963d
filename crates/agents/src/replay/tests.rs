//! Unit tests of the codecs, the ring and the file format.

use super::*;

fn codec() -> ObsCodec {
    ObsCodec::new(
        vec![
            PlaneCodec::Tri { unknown: 0.5 },
            PlaneCodec::Bit,
            PlaneCodec::U8,
        ],
        10,
    )
}

#[test]
fn codec_round_trip() {
    let c = codec();
    let mut map = vec![0.0f32; 30];
    for i in 0..10 {
        map[i] = [0.0, 1.0, 0.5][i % 3];
        map[10 + i] = (i % 2) as f32;
        map[20 + i] = i as f32 / 9.0;
    }
    let mut b = vec![0u8; c.bytes()];
    assert_eq!(c.bytes(), 3 + 2 + 10);
    c.encode(&map, &mut b);
    let mut out = vec![0.0f32; 30];
    c.decode(&b, &mut out);
    assert_eq!(out[..20], map[..20]);
    for i in 20..30 {
        assert!((out[i] - map[i]).abs() <= 0.5 / 255.0 + 1e-7);
    }
}

fn frame(v: f32) -> Vec<f32> {
    let mut m = vec![0.0f32; 30];
    m[20] = v;
    m
}

#[test]
fn frames_shared_and_flags_kept_apart() {
    let mut r = ReplayBuffer::new(codec(), 1, 8);
    r.begin_episode(&frame(0.0), &[0.0]);
    r.push(1, 1.0, false, false, &frame(0.2), &[1.0]);
    r.push(2, 2.0, false, true, &frame(0.4), &[2.0]);
    r.begin_episode(&frame(0.6), &[3.0]);
    r.push(3, 3.0, true, false, &frame(0.8), &[4.0]);
    assert_eq!(r.len(), 3);
    let mut b = SampledBatch::default();
    r.get(1, &mut b);
    assert_eq!((b.actions[0], b.rewards[0]), (2, 2.0));
    assert_eq!((b.obs_aux[0], b.next_aux[0]), (1.0, 2.0));
    assert!(
        !b.terminated[0] && b.truncated[0],
        "a timeout must not mask the bootstrap"
    );
    r.get(2, &mut b);
    assert_eq!((b.obs_aux[0], b.next_aux[0]), (3.0, 4.0));
    assert!(b.terminated[0] && !b.truncated[0]);
}

#[test]
fn n_step_returns_stop_at_episode_ends() {
    let mut r = ReplayBuffer::new(codec(), 1, 16);
    r.begin_episode(&frame(0.0), &[0.0]);
    r.push(0, 1.0, false, false, &frame(0.0), &[1.0]);
    r.push(0, 2.0, false, false, &frame(0.0), &[2.0]);
    r.push(0, 4.0, false, true, &frame(0.0), &[3.0]);
    r.begin_episode(&frame(0.0), &[10.0]);
    r.push(0, 8.0, true, false, &frame(0.0), &[11.0]);
    let mut b = SampledBatch::default();
    r.get_n(0, 3, 0.5, &mut b);
    assert_eq!(b.rewards[0], 1.0 + 0.5 * 2.0 + 0.25 * 4.0);
    assert_eq!((b.next_aux[0], b.discount[0]), (3.0, 0.125));
    assert!(
        b.truncated[0] && !b.terminated[0],
        "the timeout still bootstraps"
    );
    // Starting at the second transition, the window ends at the timeout (2 steps).
    r.get_n(1, 3, 0.5, &mut b);
    assert_eq!((b.rewards[0], b.discount[0]), (2.0 + 0.5 * 4.0, 0.25));
    // It never crosses into the next episode, and a terminal state has no bootstrap.
    r.get_n(2, 3, 0.5, &mut b);
    assert_eq!((b.rewards[0], b.next_aux[0]), (4.0, 3.0));
    r.get_n(3, 3, 0.5, &mut b);
    assert_eq!((b.rewards[0], b.discount[0]), (8.0, 0.0));
    assert!(b.terminated[0]);
}

#[test]
fn ring_wraps_and_drops_oldest() {
    let mut r = ReplayBuffer::new(codec(), 1, 4);
    r.begin_episode(&frame(0.0), &[0.0]);
    for i in 1..=10 {
        r.push(i, i as f32, false, false, &frame(0.0), &[i as f32]);
    }
    assert_eq!(r.len(), 4);
    let mut b = SampledBatch::default();
    for k in 0..4 {
        r.get(k, &mut b);
        assert_eq!(b.actions[0], 7 + k);
        assert_eq!(b.obs_aux[0], (6 + k) as f32);
        assert_eq!(b.next_aux[0], (7 + k) as f32);
    }
}

#[test]
fn short_episodes_evict_transitions_without_frames() {
    // One-step episodes need two frames per transition; the frame ring (4 + 0 + 2 = 6)
    // holds three such transitions, so the buffer keeps three, all intact.
    let mut r = ReplayBuffer::new(codec(), 1, 4);
    for i in 0..10 {
        r.begin_episode(&frame(0.0), &[i as f32]);
        r.push(i, 0.0, true, false, &frame(0.0), &[100.0 + i as f32]);
    }
    assert_eq!(r.len(), 3);
    let mut b = SampledBatch::default();
    for k in 0..3 {
        r.get(k, &mut b);
        assert_eq!(b.obs_aux[0], (7 + k) as f32);
        assert_eq!(b.next_aux[0], (107 + k) as f32);
    }
}

#[test]
fn file_round_trip_is_exact_and_damage_is_an_error() {
    // Partly filled, then wrapped: both round-trip to the same bytes and the same batches.
    for pushes in [5usize, 23] {
        let mut r = ReplayBuffer::new(codec(), 2, 8);
        r.begin_episode(&frame(0.25), &[0.0, 1.0]);
        for i in 1..=pushes {
            let end = i % 7 == 0;
            let cut = !end && i % 11 == 0;
            let v = (i % 5) as f32 / 4.0;
            r.push_labelled(
                i % 3,
                i as f32 * 0.5,
                end,
                cut,
                (i as u64 * 0x9E37) & 0x7FFF,
                &frame(v),
                &[i as f32, -1.0],
            );
            if end || cut {
                r.begin_episode(&frame(v), &[i as f32, 0.0]);
            }
        }
        let mut bytes = Vec::new();
        r.write_to(77, &mut bytes).unwrap();
        let (back, tag) = ReplayBuffer::read_from(codec(), 2, 8, &mut bytes.as_slice()).unwrap();
        assert_eq!(tag, 77);
        let mut again = Vec::new();
        back.write_to(77, &mut again).unwrap();
        assert_eq!(again, bytes);
        assert_eq!(back.len(), r.len());
        let (mut a, mut b) = (SampledBatch::default(), SampledBatch::default());
        for k in 0..r.len() {
            r.get_n(k, 3, 0.9, &mut a);
            back.get_n(k, 3, 0.9, &mut b);
            assert_eq!(
                (&a.obs, &a.next_obs, &a.next_aux),
                (&b.obs, &b.next_obs, &b.next_aux)
            );
            assert_eq!(a.rewards, b.rewards);
            assert_eq!(a.terminated, b.terminated);
            assert_eq!(a.unsafe_actions, b.unsafe_actions);
        }
        // The format before the commands (NAVRPL02: no command array) reads with zero
        // commands; the one before the verdicts (NAVRPL01) with zero verdicts too.
        let nt = pushes.min(8);
        let mut v2 = bytes.clone();
        v2[..8].copy_from_slice(b"NAVRPL02");
        let end = v2.len() - 8;
        v2.drain(end - nt * 8..end);
        let (old, _) = ReplayBuffer::read_from(codec(), 2, 8, &mut v2.as_slice()).unwrap();
        for k in 0..r.len() {
            r.get_n(k, 3, 0.9, &mut a);
            old.get_n(k, 3, 0.9, &mut b);
            assert_eq!((&a.obs, &a.unsafe_actions), (&b.obs, &b.unsafe_actions));
        }
        let mut v1 = v2.clone();
        v1[..8].copy_from_slice(b"NAVRPL01");
        let end = v1.len() - 8;
        v1.drain(end - nt * 8..end);
        let (old, _) = ReplayBuffer::read_from(codec(), 2, 8, &mut v1.as_slice()).unwrap();
        for k in 0..r.len() {
            r.get_n(k, 3, 0.9, &mut a);
            old.get_n(k, 3, 0.9, &mut b);
            assert_eq!((&a.obs, &a.rewards), (&b.obs, &b.rewards));
            assert_eq!(b.unsafe_actions, vec![0]);
        }
        // Truncated, another capacity, not a buffer: errors, not panics.
        let cut = &bytes[..bytes.len() - 3];
        assert!(ReplayBuffer::read_from(codec(), 2, 8, &mut &cut[..]).is_err());
        let e = ReplayBuffer::read_from(codec(), 2, 9, &mut bytes.as_slice()).unwrap_err();
        assert!(e.contains("capacity"), "{e}");
        assert!(ReplayBuffer::read_from(codec(), 2, 8, &mut &b"junk"[..]).is_err());
    }
}

#[test]
fn continuous_commands_round_trip_through_the_file() {
    let mut r = ReplayBuffer::new(codec(), 2, 8);
    r.begin_episode(&frame(0.25), &[0.0, 1.0]);
    for i in 1..=11usize {
        let end = i % 4 == 0;
        let y = [i as f32 / 16.0 - 0.3, -(i as f32) / 32.0];
        r.push_command(y, i as f32, end, false, &frame(0.5), &[i as f32, 0.0]);
        if end {
            r.begin_episode(&frame(0.0), &[i as f32, 0.0]);
        }
    }
    let mut bytes = Vec::new();
    r.write_to(11, &mut bytes).unwrap();
    let (back, _) = ReplayBuffer::read_from(codec(), 2, 8, &mut bytes.as_slice()).unwrap();
    let (mut a, mut b) = (SampledBatch::default(), SampledBatch::default());
    assert_eq!(back.len(), r.len());
    for k in 0..r.len() {
        r.get(k, &mut a);
        back.get(k, &mut b);
        assert_eq!((&a.commands, &a.rewards), (&b.commands, &b.rewards));
        assert!(a.commands.iter().all(|&c| c != 0.0), "{:?}", a.commands);
    }
}
