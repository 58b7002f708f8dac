//! The server side of the process protocol: [`serve`] answers a client's requests for one unit.

use std::collections::HashMap;
use std::io::{BufReader, BufWriter, Read, Write};
use std::panic::{catch_unwind, AssertUnwindSafe};

use super::protocol::{
    self, description_to_wire, error_to_wire, life_cycle_to_wire, read_frame, request, response,
    show_bytes, step_outcome_to_wire, FrameError, HelloReply, Request, Response, StateHandle,
    Values, WireError, MAX_GET_REAL_VALUES, PREAMBLE, PROTOCOL_VERSION,
};
use crate::contract::{CoSimulationUnit, MbdError, UnitState};

/// Why [`serve`] stopped before the end of its input.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// Reading requests or writing responses failed.
    #[error("I/O error on the protocol stream: {0}")]
    Io(#[from] std::io::Error),
    /// The client broke the protocol (a missing preamble, a malformed frame, another protocol
    /// version, no handshake); it was sent a fatal error answer first.
    #[error("protocol error: {0}")]
    Protocol(String),
    /// The model panicked in a call; the client was sent a fatal error answer first.
    #[error("the model panicked in `{call}`: {message}")]
    ModelPanicked {
        /// The call.
        call: &'static str,
        /// The panic's message.
        message: String,
    },
}

/// `who` in handshakes: the crate and its version.
pub(crate) const SOFTWARE: &str = concat!("hpgr-mbd ", env!("CARGO_PKG_VERSION"));

/// Serves `unit` over a byte stream: reads [`Request`]s from `input`, answers each with one
/// [`Response`] on `output` (see [`protocol`] for the layout), until `input` ends
/// at a frame boundary (`Ok`). A `terminate` request moves the unit to `Terminated` and serving
/// goes on (variables may still be read); the client ends the exchange by closing `input`.
///
/// Bad input never panics: a missing preamble, a malformed frame, a protocol-version mismatch or
/// a request before the handshake is answered by a fatal error response, and `serve` returns
/// [`ServeError::Protocol`]. A model that panics is answered likewise
/// ([`ServeError::ModelPanicked`]). Snapshots from `get_state` are kept in a table until the
/// client frees them.
pub fn serve(
    unit: Box<dyn CoSimulationUnit>,
    input: impl Read,
    output: impl Write,
) -> Result<(), ServeError> {
    let mut server = Server {
        unit,
        states: HashMap::new(),
        next_handle: 1,
        greeted: false,
        output: BufWriter::new(output),
    };
    let mut input = BufReader::new(input);
    server.output.write_all(PREAMBLE)?;
    server.output.flush()?;

    // The client's preamble. An input that ends before its first byte is a client that went
    // away at once: a clean end.
    let mut got = Vec::with_capacity(PREAMBLE.len());
    while got.len() < PREAMBLE.len() {
        let mut b = [0u8; 1];
        match input.read(&mut b) {
            Ok(0) if got.is_empty() => return Ok(()),
            Ok(0) => break,
            Ok(_) => {
                got.push(b[0]);
                if !PREAMBLE.starts_with(&got) {
                    break;
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e.into()),
        }
    }
    if got != PREAMBLE {
        let message = format!(
            "the input does not start with the hpgr-mbd preamble {}: got {}",
            show_bytes(PREAMBLE, 16),
            show_bytes(&got, 64)
        );
        return server.fatal(0, message);
    }

    loop {
        let request: Request = match read_frame(&mut input) {
            Ok(Some(r)) => r,
            Ok(None) => return Ok(()),
            Err(FrameError::Io(e)) => return Err(e.into()),
            Err(e) => return server.fatal(0, format!("unreadable request: {e}")),
        };
        server.answer(request)?;
    }
}

struct Server<W: Write> {
    unit: Box<dyn CoSimulationUnit>,
    states: HashMap<u64, UnitState>,
    next_handle: u64,
    greeted: bool,
    output: BufWriter<W>,
}

impl<W: Write> Server<W> {
    fn send(&mut self, id: u64, reply: response::Reply) -> Result<(), ServeError> {
        let response = Response {
            id,
            life_cycle: life_cycle_to_wire(self.unit.life_cycle()) as i32,
            reply: Some(reply),
        };
        self.output.write_all(&protocol::encode_frame(&response))?;
        self.output.flush()?;
        Ok(())
    }

    /// Sends a fatal error answer and returns the protocol error.
    fn fatal(&mut self, id: u64, message: String) -> Result<(), ServeError> {
        let wire = WireError {
            message: message.clone(),
            fatal: true,
            kind: None,
        };
        // The client may be gone already; the protocol error is what matters.
        let _ = self.send(id, response::Reply::Error(wire));
        Err(ServeError::Protocol(message))
    }

    fn answer(&mut self, request: Request) -> Result<(), ServeError> {
        let id = request.id;
        for handle in &request.free_state_handles {
            self.states.remove(handle);
        }
        let Some(call) = request.call else {
            let wire = WireError {
                message: format!(
                    "request {id} has no call this server knows (it speaks protocol version \
                     {PROTOCOL_VERSION})"
                ),
                fatal: false,
                kind: None,
            };
            return self.send(id, response::Reply::Error(wire));
        };
        if let request::Call::Hello(hello) = &call {
            if hello.protocol_version != PROTOCOL_VERSION {
                return self.fatal(
                    id,
                    format!(
                        "the client `{}` speaks protocol version {}, this server ({SOFTWARE}) \
                         speaks version {PROTOCOL_VERSION}",
                        hello.client, hello.protocol_version
                    ),
                );
            }
            self.greeted = true;
        } else if !self.greeted {
            return self.fatal(
                id,
                "the first request must be the `hello` handshake".to_string(),
            );
        }
        let name = call_name(&call);
        match catch_unwind(AssertUnwindSafe(|| self.dispatch(call))) {
            Ok(Ok(reply)) => self.send(id, reply),
            Ok(Err(e)) => self.send(id, response::Reply::Error(error_to_wire(&e, false))),
            Err(panic) => {
                let message = panic
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "(no message)".to_string());
                let _ = self.fatal(id, format!("the model panicked in `{name}`: {message}"));
                Err(ServeError::ModelPanicked {
                    call: name,
                    message,
                })
            }
        }
    }

    fn dispatch(&mut self, call: request::Call) -> Result<response::Reply, MbdError> {
        use request::Call;
        use response::Reply;
        let done = || Reply::Done(protocol::Empty {});
        let unit = &mut self.unit;
        Ok(match call {
            Call::Hello(_) => Reply::Hello(HelloReply {
                protocol_version: PROTOCOL_VERSION,
                model_name: unit.model_description().model_name.clone(),
                server: SOFTWARE.to_string(),
            }),
            Call::Describe(_) => Reply::Description(description_to_wire(unit.model_description())),
            Call::Setup(s) => {
                unit.setup(s.start_s, s.stop_s, s.tolerance)?;
                done()
            }
            Call::EnterInitialization(_) => {
                unit.enter_initialization()?;
                done()
            }
            Call::ExitInitialization(_) => {
                unit.exit_initialization()?;
                done()
            }
            Call::SetReal(s) => {
                unit.set_real(&s.value_references, &s.values)?;
                done()
            }
            Call::GetReal(g) => {
                if g.value_count > MAX_GET_REAL_VALUES {
                    return Err(MbdError::InvalidValue {
                        name: "value_count".into(),
                        value: g.value_count as f64,
                        reason: format!(
                            "a `get_real` may read at most {MAX_GET_REAL_VALUES} values"
                        ),
                    });
                }
                // The bound above keeps the count within usize on every platform.
                let mut values = vec![0.0; g.value_count as usize];
                unit.get_real(&g.value_references, &mut values)?;
                Reply::Values(Values { values })
            }
            Call::DoStep(s) => {
                let outcome = unit.do_step(s.t_s, s.h_s)?;
                Reply::Step(protocol::StepReply {
                    outcome: step_outcome_to_wire(outcome) as i32,
                })
            }
            Call::GetState(_) => {
                let state = unit.get_state()?;
                let handle = self.next_handle;
                self.next_handle += 1;
                self.states.insert(handle, state);
                Reply::State(StateHandle { handle })
            }
            Call::SetState(h) => {
                let Some(state) = self.states.get(&h.handle) else {
                    return Err(MbdError::ForeignState {
                        expected: unit.model_description().model_name.clone(),
                        found: format!(
                            "no snapshot with handle {} on the server (never made, or freed)",
                            h.handle
                        ),
                    });
                };
                unit.set_state(state)?;
                done()
            }
            Call::FreeState(f) => {
                for handle in &f.handles {
                    self.states.remove(handle);
                }
                done()
            }
            Call::Terminate(_) => {
                unit.terminate()?;
                done()
            }
        })
    }
}

/// The contract's name of `call`.
pub(crate) fn call_name(call: &request::Call) -> &'static str {
    use request::Call;
    match call {
        Call::Hello(_) => "hello",
        Call::Describe(_) => "describe",
        Call::Setup(_) => "setup",
        Call::EnterInitialization(_) => "enter_initialization",
        Call::ExitInitialization(_) => "exit_initialization",
        Call::SetReal(_) => "set_real",
        Call::GetReal(_) => "get_real",
        Call::DoStep(_) => "do_step",
        Call::GetState(_) => "get_state",
        Call::SetState(_) => "set_state",
        Call::FreeState(_) => "free_state",
        Call::Terminate(_) => "terminate",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analytic::AnalyticRoll;
    use crate::process::protocol::{encode_frame, error_from_wire, Empty, Hello};
    use request::Call;
    use response::Reply;

    fn input(calls: Vec<Call>) -> Vec<u8> {
        let mut bytes = PREAMBLE.to_vec();
        let hello = Call::Hello(Hello {
            protocol_version: PROTOCOL_VERSION,
            client: "test".into(),
        });
        for (i, call) in std::iter::once(hello).chain(calls).enumerate() {
            bytes.extend(encode_frame(&Request {
                id: i as u64 + 1,
                free_state_handles: vec![],
                call: Some(call),
            }));
        }
        bytes
    }

    fn responses(mut output: &[u8]) -> Vec<Response> {
        assert_eq!(&output[..PREAMBLE.len()], PREAMBLE);
        output = &output[PREAMBLE.len()..];
        let mut all = vec![];
        while let Some(r) = read_frame::<Response>(&mut output).unwrap() {
            all.push(r);
        }
        all
    }

    fn run(bytes: &[u8]) -> (Result<(), ServeError>, Vec<Response>) {
        let mut out = Vec::new();
        let r = serve(Box::new(AnalyticRoll::new()), bytes, &mut out);
        (r, responses(&out))
    }

    #[test]
    fn freed_handles_are_forgotten() {
        let e = || Empty {};
        let (r, resp) = run(&input(vec![
            Call::Setup(protocol::Setup {
                start_s: 0.0,
                stop_s: None,
                tolerance: None,
            }),
            Call::EnterInitialization(e()),
            Call::ExitInitialization(e()),
            Call::GetState(e()),
            Call::SetState(StateHandle { handle: 1 }),
            Call::FreeState(protocol::FreeState { handles: vec![1] }),
            Call::SetState(StateHandle { handle: 1 }),
        ]));
        r.unwrap();
        assert_eq!(resp.len(), 8);
        assert!(resp.iter().enumerate().all(|(i, r)| r.id == i as u64 + 1));
        assert_eq!(resp[4].reply, Some(Reply::State(StateHandle { handle: 1 })));
        assert_eq!(resp[5].reply, Some(Reply::Done(Empty {})));
        let Some(Reply::Error(err)) = resp[7].reply.clone() else {
            panic!("{:?}", resp[7]);
        };
        assert!(matches!(
            error_from_wire(err).unwrap(),
            MbdError::ForeignState { .. }
        ));
    }

    #[test]
    fn malformed_input_gets_a_fatal_answer() {
        // No preamble.
        let (r, resp) = run(b"hello\n");
        assert!(matches!(r, Err(ServeError::Protocol(_))), "{r:?}");
        let Some(Reply::Error(err)) = &resp[0].reply else {
            panic!("{resp:?}");
        };
        assert!(err.fatal && err.message.contains("preamble"), "{err:?}");

        // A truncated frame after the handshake.
        let mut bytes = input(vec![]);
        bytes.extend([0x20, 0x01, 0x02]);
        let (r, resp) = run(&bytes);
        assert!(matches!(r, Err(ServeError::Protocol(_))), "{r:?}");
        assert_eq!(resp.len(), 2);
        assert!(matches!(&resp[1].reply, Some(Reply::Error(e)) if e.fatal));

        // A frame that is not a request.
        let mut bytes = input(vec![]);
        bytes.extend([0x03, 0xff, 0xff, 0xff]);
        let (r, _) = run(&bytes);
        assert!(matches!(r, Err(ServeError::Protocol(_))), "{r:?}");

        // A call before the handshake.
        let mut bytes = PREAMBLE.to_vec();
        bytes.extend(encode_frame(&Request {
            id: 1,
            free_state_handles: vec![],
            call: Some(Call::Describe(Empty {})),
        }));
        let (r, _) = run(&bytes);
        assert!(matches!(r, Err(ServeError::Protocol(_))), "{r:?}");

        // Another protocol version.
        let mut bytes = PREAMBLE.to_vec();
        bytes.extend(encode_frame(&Request {
            id: 1,
            free_state_handles: vec![],
            call: Some(Call::Hello(Hello {
                protocol_version: PROTOCOL_VERSION + 1,
                client: "future".into(),
            })),
        }));
        let (r, _) = run(&bytes);
        assert!(
            matches!(&r, Err(ServeError::Protocol(m)) if m.contains("version")),
            "{r:?}"
        );

        // Empty input: a clean end.
        let (r, _) = run(b"");
        r.unwrap();
    }

    #[test]
    fn an_empty_request_is_a_non_fatal_error() {
        let mut bytes = input(vec![]);
        bytes.extend(encode_frame(&Request {
            id: 2,
            free_state_handles: vec![],
            call: None,
        }));
        bytes.extend(encode_frame(&Request {
            id: 3,
            free_state_handles: vec![],
            call: Some(Call::Describe(Empty {})),
        }));
        let (r, resp) = run(&bytes);
        r.unwrap();
        assert!(matches!(&resp[1].reply, Some(Reply::Error(e)) if !e.fatal));
        assert!(matches!(&resp[2].reply, Some(Reply::Description(_))));
    }
}
