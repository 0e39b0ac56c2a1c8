//! Property tests of the Bowler codec and parser: round trips of random frames, and random
//! bytes that never panic and never leave the parser holding more than one frame.

use pneubench_protocol::{Frame, Framing, MAX_ARGS_LEN, MAX_FRAME_LEN, Method, Parser};
use proptest::prelude::*;

fn method() -> impl Strategy<Value = Method> {
    prop_oneof![
        Just(Method::Status),
        Just(Method::Get),
        Just(Method::Post),
        Just(Method::Critical),
        Just(Method::Async),
        any::<u8>().prop_map(Method::from_byte),
    ]
}

fn framing() -> impl Strategy<Value = Framing> {
    prop_oneof![Just(Framing::Legacy), Just(Framing::WithDataChecksum)]
}

prop_compose! {
    fn frame()(mac in any::<[u8; 6]>(), method in method(), upstream in any::<bool>(), id in 0u8..128,
               rpc in any::<[u8; 4]>(), args in proptest::collection::vec(any::<u8>(), 0..=MAX_ARGS_LEN)) -> Frame {
        let mut frame = Frame::new(mac, method, rpc);
        frame.upstream = upstream;
        frame.id = id;
        frame.set_args(&args).unwrap();
        frame
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn decode_of_encode_is_identity(frame in frame(), framing in framing()) {
        let mut bytes = [0u8; MAX_FRAME_LEN];
        let n = frame.encode(framing, &mut bytes).unwrap();
        prop_assert_eq!(Frame::decode(&bytes[..n], framing).unwrap(), frame);
        // The parser delivers it too, from a byte stream.
        let mut parser = Parser::new(framing);
        let delivered: Vec<Frame> = bytes[..n].iter().filter_map(|&b| parser.push(b)).collect();
        prop_assert_eq!(delivered, vec![frame]);
        prop_assert_eq!(parser.buffered(), 0);
    }

    #[test]
    fn random_bytes_never_panic_nor_pile_up(bytes in proptest::collection::vec(any::<u8>(), 0..4000), framing in framing()) {
        let mut parser = Parser::new(framing);
        for b in bytes {
            let _ = parser.push(b);
            prop_assert!(parser.buffered() < MAX_FRAME_LEN);
        }
        let _ = Frame::decode(&[], framing);
    }

    /// Garbage that holds no 0x03 before a frame never hides the frame.
    #[test]
    fn frames_survive_leading_garbage(garbage in proptest::collection::vec(any::<u8>().prop_filter("not 0x03", |b| *b != 3), 0..300),
                                      frame in frame(), framing in framing()) {
        let mut bytes = [0u8; MAX_FRAME_LEN];
        let n = frame.encode(framing, &mut bytes).unwrap();
        let mut parser = Parser::new(framing);
        let delivered: Vec<Frame> = garbage.iter().chain(&bytes[..n]).filter_map(|&b| parser.push(b)).collect();
        prop_assert_eq!(delivered, vec![frame]);
    }
}
