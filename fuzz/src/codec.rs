//! The `codec_decode` harness: arbitrary bytes through the protocol's frame and stream decoders
//! (`protocol/src/codec.rs`, `docs/protocol.md` §3).
//!
//! Shared by the fuzz target (`fuzz/fuzz_targets/codec_decode.rs`) and the bounded property test
//! (`protocol/tests/fuzz_props.rs`, which includes this file). [`check`] panics when an invariant
//! fails; returning is a pass.
//!
//! The first byte picks a mode:
//! * even: the rest is a byte stream. It is fed to a [`Decoder`] in chunks (the chunk length
//!   from the mode byte) and must give the same results as one whole push and as the model of
//!   `docs/protocol.md` §3 (split at 0x00, a run of more than 64 bytes is *oversize*, otherwise
//!   [`decode_frame`] of the run); an unsynced decoder gives the same, except that the first run
//!   only yields a frame when it is a valid one and never a reject. Every accepted frame
//!   re-encodes to exactly the bytes it was read from (the encoding is canonical), decodes back
//!   to itself from its raw and its wire form, and its wire form has no 0x00 but the last byte.
//! * odd: the rest (at most [`MAX_BODY`] bytes) is a frame body `type | flags | seq | payload`
//!   that gets a valid CRC and COBS, so the checks behind the CRC are reached: the verdict must
//!   be the one `docs/protocol.md` §3 orders (too short, unknown type, wrong length, flags, field
//!   ranges), and an accepted frame's raw form must be the body and CRC it came from.

use protocol::Frame;
use protocol::codec::{
    DECODER_CAPACITY, Decoder, FrameError, HEADER_LEN, MAX_RAW_FRAME, MAX_WIRE_FRAME, crc16,
    decode_frame, decode_raw, encode_wire, payload_len, raw_frame,
};

/// The longest body the odd mode builds a frame from [bytes]: a few past the largest frame, so
/// that over-long payloads are tried too.
pub const MAX_BODY: usize = 60;

/// Runs every check on one input; panics on a violation.
pub fn check(data: &[u8]) {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    if mode % 2 == 0 {
        stream(rest, usize::from(mode / 2) % 70 + 1);
    } else {
        body(rest);
    }
}

/// The results of `docs/protocol.md` §3 for a stream: one per 0x00 that ends a non-empty run.
fn model(bytes: &[u8], unsynced: bool) -> Vec<Result<Frame, FrameError>> {
    let mut out = Vec::new();
    let mut segments = bytes.split(|&b| b == 0).peekable();
    let mut first = true;
    while let Some(seg) = segments.next() {
        // The last piece has no delimiter after it: still accumulating.
        if segments.peek().is_none() {
            break;
        }
        let r = if seg.len() > DECODER_CAPACITY {
            Some(Err(FrameError::Oversize))
        } else if seg.is_empty() {
            None
        } else {
            Some(decode_frame(seg))
        };
        if unsynced && first {
            first = false;
            if let Some(Ok(f)) = r {
                out.push(Ok(f));
            }
            continue;
        }
        first = false;
        out.extend(r);
    }
    out
}

fn run(d: &mut Decoder, bytes: &[u8], chunk: usize) -> Vec<Result<Frame, FrameError>> {
    let mut out = Vec::new();
    for c in bytes.chunks(chunk) {
        d.push_results(c, |r| out.push(r));
    }
    out
}

fn stream(bytes: &[u8], chunk: usize) {
    let chunked = run(&mut Decoder::new(), bytes, chunk);
    let whole = run(&mut Decoder::new(), bytes, bytes.len().max(1));
    assert_eq!(chunked, whole, "chunks of {chunk} bytes change the results");
    assert_eq!(chunked, model(bytes, false), "the decoder departs from §3");
    let mut u = Decoder::new_unsynced();
    assert_eq!(run(&mut u, bytes, chunk), model(bytes, true), "unsynced");
    let mut d = Decoder::new();
    let results = run(&mut d, bytes, chunk);
    let stats = *d.stats();
    let accepted = results.iter().filter(|r| r.is_ok()).count() as u64;
    assert_eq!(stats.frames, accepted, "frames counted");
    assert_eq!(
        stats.errors(),
        results.len() as u64 - accepted,
        "rejects counted"
    );
    // Each accepted frame against the run it came from.
    let runs: Vec<&[u8]> = bytes.split(|&b| b == 0).filter(|s| !s.is_empty()).collect();
    // Results come one per non-empty terminated run, in order.
    for (r, seg) in results.iter().zip(runs) {
        if let Ok(f) = r {
            round_trips(f);
            let wire = encode_wire(f);
            assert_eq!(
                &wire[..wire.len() - 1],
                seg,
                "non-canonical encoding accepted"
            );
        }
    }
}

fn round_trips(f: &Frame) {
    let mut raw = [0u8; MAX_RAW_FRAME];
    let n = raw_frame(f, &mut raw);
    assert_eq!(
        decode_raw(&raw[..n]),
        Ok(*f),
        "raw form does not decode back"
    );
    let wire = encode_wire(f);
    assert!(wire.len() <= MAX_WIRE_FRAME);
    assert_eq!(wire.last(), Some(&0), "wire form ends in 0x00");
    assert!(!wire[..wire.len() - 1].contains(&0), "0x00 inside a frame");
    assert_eq!(decode_frame(&wire[..wire.len() - 1]), Ok(*f), "wire form");
}

fn body(rest: &[u8]) {
    let body = &rest[..rest.len().min(MAX_BODY)];
    let mut raw = body.to_vec();
    raw.extend_from_slice(&crc16(body).to_le_bytes());
    let mut wire = vec![0u8; cobs::max_encoding_length(raw.len()) + 1];
    let n = cobs::try_encode(&raw, &mut wire).expect("max_encoding_length suffices");
    wire.truncate(n);
    wire.push(0);
    // MAX_BODY keeps the encoded frame within the decoder's capacity.
    assert!(n <= DECODER_CAPACITY);
    let got = run(&mut Decoder::new(), &wire, wire.len());
    assert_eq!(got.len(), 1, "one delimiter, one result");
    let verdict = &got[0];
    assert_eq!(
        *verdict,
        decode_raw(&raw),
        "stream and raw decoders disagree"
    );
    // docs/protocol.md §3's order, behind a valid CRC.
    if body.len() < HEADER_LEN {
        assert!(
            matches!(verdict, Err(FrameError::TooShort { .. })),
            "{verdict:?}"
        );
        return;
    }
    let Some(expected) = payload_len(body[0]) else {
        assert_eq!(*verdict, Err(FrameError::UnknownType(body[0])));
        return;
    };
    if body.len() - HEADER_LEN != expected {
        assert!(
            matches!(verdict, Err(FrameError::Length { .. })),
            "{verdict:?}"
        );
        return;
    }
    if body[1] != 0 {
        assert_eq!(*verdict, Err(FrameError::Flags(body[1])));
        return;
    }
    match verdict {
        Ok(f) => {
            round_trips(f);
            let mut back = [0u8; MAX_RAW_FRAME];
            let m = raw_frame(f, &mut back);
            assert_eq!(
                &back[..m],
                &raw[..],
                "accepted frame re-encodes differently"
            );
        }
        Err(e) => assert!(matches!(e, FrameError::Field { .. }), "{e:?}"),
    }
}
