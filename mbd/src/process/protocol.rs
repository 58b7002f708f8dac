//! The wire protocol between a [`ProcessUnit`](super::ProcessUnit) client and the `hpgr-mbd`
//! server: prost messages, their framing, and the conversions to and from the contract's types.
//!
//! # Stream layout
//!
//! Each direction starts with the 8-byte [`PREAMBLE`] (`hpgr-mbd`), so that a child that is not an
//! `hpgr-mbd` server (a shell banner, a `println!` in a model) is recognised at its first byte
//! instead of being read as a frame length. After the preamble come frames: each one protobuf
//! message with a varint length prefix (prost's `encode_length_delimited`), at most
//! [`MAX_FRAME_BYTES`] long. The client sends [`Request`]s, the server answers each with exactly one
//! [`Response`] carrying the same `id`, in order.
//!
//! # Exchanges
//!
//! 1. Handshake: the first request is [`request::Call::Hello`] with [`PROTOCOL_VERSION`]; the
//!    server answers [`response::Reply::Hello`] with its version and model name, or a fatal error
//!    if it does not speak that version.
//! 2. Then one request per contract call (`describe`, `setup`, `enter_initialization`,
//!    `exit_initialization`, `set_real`, `get_real`, `do_step`, `get_state`, `set_state`,
//!    `free_state`, `terminate`). Every response carries the unit's life-cycle state after the
//!    call; a refused call is answered by a [`WireError`] from which [`error_from_wire`] rebuilds
//!    the same [`MbdError`].
//! 3. `get_state` keeps the snapshot in a table on the server and returns an integer handle;
//!    `set_state` restores by handle; handles are freed by `free_state`, or by listing them in any
//!    request's `free_state_handles` (which the server applies before the call, so freeing costs
//!    no round trip).
//! 4. The server serves until its input ends (end of file at a frame boundary: exit status 0). A
//!    `terminate` moves the unit to `Terminated` but the server keeps answering (the contract allows
//!    `get_real` after `terminate`); the client ends it by closing the server's stdin.
//!
//! A malformed frame is answered by a [`WireError`] with `fatal = true` (and `id` 0 if the request
//! could not be read), after which the server exits with status 1.

use prost::Message;

use crate::contract::{Causality, LifeCycle, MbdError, ModelDescription, StepOutcome, Variable};

/// The version of this protocol; client and server must speak the same one.
pub const PROTOCOL_VERSION: u32 = 1;

/// The first 8 bytes of each direction of the stream.
pub const PREAMBLE: &[u8; 8] = b"hpgr-mbd";

/// The largest frame (message body, without its length prefix) either side accepts, bytes.
pub const MAX_FRAME_BYTES: usize = 256 << 20;

/// The most values one `get_real` may ask for (so that the answer fits in a frame).
pub const MAX_GET_REAL_VALUES: u64 = (MAX_FRAME_BYTES / 16) as u64;

/// [`LifeCycle`] on the wire.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, prost::Enumeration)]
#[repr(i32)]
pub enum WireLifeCycle {
    /// Not set (a protocol error where a state is expected).
    Unspecified = 0,
    /// [`LifeCycle::Instantiated`].
    Instantiated = 1,
    /// [`LifeCycle::SetUp`].
    SetUp = 2,
    /// [`LifeCycle::Initializing`].
    Initializing = 3,
    /// [`LifeCycle::Stepping`].
    Stepping = 4,
    /// [`LifeCycle::Terminated`].
    Terminated = 5,
}

/// [`Causality`] on the wire.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, prost::Enumeration)]
#[repr(i32)]
pub enum WireCausality {
    /// Not set (a protocol error).
    Unspecified = 0,
    /// [`Causality::Parameter`].
    Parameter = 1,
    /// [`Causality::Input`].
    Input = 2,
    /// [`Causality::Output`].
    Output = 3,
    /// [`Causality::Local`].
    Local = 4,
}

/// [`StepOutcome`] on the wire.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, prost::Enumeration)]
#[repr(i32)]
pub enum WireStepOutcome {
    /// Not set (a protocol error).
    Unspecified = 0,
    /// [`StepOutcome::Ok`].
    Ok = 1,
    /// [`StepOutcome::Discard`].
    Discard = 2,
}

/// A message with no fields (the argument of argument-less calls, the answer `done`).
#[derive(Clone, PartialEq, prost::Message)]
pub struct Empty {}

/// The client's half of the handshake.
#[derive(Clone, PartialEq, prost::Message)]
pub struct Hello {
    /// The protocol version the client speaks ([`PROTOCOL_VERSION`]).
    #[prost(uint32, tag = "1")]
    pub protocol_version: u32,
    /// Who the client is, for the server's messages (e.g. `hpgr-mbd 0.1.0`).
    #[prost(string, tag = "2")]
    pub client: String,
}

/// The server's half of the handshake.
#[derive(Clone, PartialEq, prost::Message)]
pub struct HelloReply {
    /// The protocol version the server speaks.
    #[prost(uint32, tag = "1")]
    pub protocol_version: u32,
    /// The served unit's model name (its [`ModelDescription::model_name`]).
    #[prost(string, tag = "2")]
    pub model_name: String,
    /// Who the server is (e.g. `hpgr-mbd 0.1.0`).
    #[prost(string, tag = "3")]
    pub server: String,
}

/// Arguments of `setup`.
#[derive(Clone, PartialEq, prost::Message)]
pub struct Setup {
    /// Start time, s.
    #[prost(double, tag = "1")]
    pub start_s: f64,
    /// Stop time, s, if any.
    #[prost(double, optional, tag = "2")]
    pub stop_s: Option<f64>,
    /// Relative tolerance, if any.
    #[prost(double, optional, tag = "3")]
    pub tolerance: Option<f64>,
}

/// Arguments of `set_real` (the two lists are sent as given, even of different lengths, so the
/// unit itself reports a length mismatch).
#[derive(Clone, PartialEq, prost::Message)]
pub struct SetReal {
    /// Value references to set.
    #[prost(uint32, repeated, tag = "1")]
    pub value_references: Vec<u32>,
    /// Their values, each in its variable's unit.
    #[prost(double, repeated, tag = "2")]
    pub values: Vec<f64>,
}

/// Arguments of `get_real`.
#[derive(Clone, PartialEq, prost::Message)]
pub struct GetReal {
    /// Value references to read.
    #[prost(uint32, repeated, tag = "1")]
    pub value_references: Vec<u32>,
    /// Length of the caller's value slice (so the unit itself reports a length mismatch); at
    /// most [`MAX_GET_REAL_VALUES`].
    #[prost(uint64, tag = "2")]
    pub value_count: u64,
}

/// Arguments of `do_step`.
#[derive(Clone, PartialEq, prost::Message)]
pub struct DoStep {
    /// Communication point, s.
    #[prost(double, tag = "1")]
    pub t_s: f64,
    /// Step size, s.
    #[prost(double, tag = "2")]
    pub h_s: f64,
}

/// A handle of a snapshot kept by the server (the answer of `get_state`, the argument of
/// `set_state`).
#[derive(Clone, PartialEq, prost::Message)]
pub struct StateHandle {
    /// The handle (never 0).
    #[prost(uint64, tag = "1")]
    pub handle: u64,
}

/// Arguments of `free_state`.
#[derive(Clone, PartialEq, prost::Message)]
pub struct FreeState {
    /// Handles to forget (unknown handles are ignored).
    #[prost(uint64, repeated, tag = "1")]
    pub handles: Vec<u64>,
}

/// A request from the client.
#[derive(Clone, PartialEq, prost::Message)]
pub struct Request {
    /// Sequence number, echoed in the response (the client counts from 1).
    #[prost(uint64, tag = "1")]
    pub id: u64,
    /// Snapshot handles the server frees before handling the call.
    #[prost(uint64, repeated, tag = "2")]
    pub free_state_handles: Vec<u64>,
    /// The call; `None` (e.g. a call of a newer protocol) is answered by a non-fatal error.
    #[prost(
        oneof = "request::Call",
        tags = "10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21"
    )]
    pub call: Option<request::Call>,
}

/// The kinds of [`Request`].
pub mod request {
    /// One contract call (or the handshake).
    #[derive(Clone, PartialEq, prost::Oneof)]
    pub enum Call {
        /// The handshake (first request).
        #[prost(message, tag = "10")]
        Hello(super::Hello),
        /// The model description → [`super::response::Reply::Description`].
        #[prost(message, tag = "11")]
        Describe(super::Empty),
        /// `setup` → `Done`.
        #[prost(message, tag = "12")]
        Setup(super::Setup),
        /// `enter_initialization` → `Done`.
        #[prost(message, tag = "13")]
        EnterInitialization(super::Empty),
        /// `exit_initialization` → `Done`.
        #[prost(message, tag = "14")]
        ExitInitialization(super::Empty),
        /// `set_real` → `Done`.
        #[prost(message, tag = "15")]
        SetReal(super::SetReal),
        /// `get_real` → `Values`.
        #[prost(message, tag = "16")]
        GetReal(super::GetReal),
        /// `do_step` → `Step`.
        #[prost(message, tag = "17")]
        DoStep(super::DoStep),
        /// `get_state` → `State` (a handle).
        #[prost(message, tag = "18")]
        GetState(super::Empty),
        /// `set_state` by handle → `Done`.
        #[prost(message, tag = "19")]
        SetState(super::StateHandle),
        /// Frees snapshot handles → `Done`.
        #[prost(message, tag = "20")]
        FreeState(super::FreeState),
        /// `terminate` → `Done`.
        #[prost(message, tag = "21")]
        Terminate(super::Empty),
    }
}

/// One variable of a [`WireModelDescription`].
#[derive(Clone, PartialEq, prost::Message)]
pub struct WireVariable {
    /// [`Variable::name`].
    #[prost(string, tag = "1")]
    pub name: String,
    /// [`Variable::value_reference`].
    #[prost(uint32, tag = "2")]
    pub value_reference: u32,
    /// [`Variable::causality`].
    #[prost(enumeration = "WireCausality", tag = "3")]
    pub causality: i32,
    /// [`Variable::unit`].
    #[prost(string, tag = "4")]
    pub unit: String,
    /// [`Variable::start`].
    #[prost(double, tag = "5")]
    pub start: f64,
    /// [`Variable::description`].
    #[prost(string, tag = "6")]
    pub description: String,
}

/// [`ModelDescription`] on the wire.
#[derive(Clone, PartialEq, prost::Message)]
pub struct WireModelDescription {
    /// [`ModelDescription::model_name`].
    #[prost(string, tag = "1")]
    pub model_name: String,
    /// [`ModelDescription::variables`], in order.
    #[prost(message, repeated, tag = "2")]
    pub variables: Vec<WireVariable>,
}

/// The answer of `get_real`.
#[derive(Clone, PartialEq, prost::Message)]
pub struct Values {
    /// The values, one per value reference asked for.
    #[prost(double, repeated, tag = "1")]
    pub values: Vec<f64>,
}

/// The answer of `do_step`.
#[derive(Clone, PartialEq, prost::Message)]
pub struct StepReply {
    /// Ok or Discard.
    #[prost(enumeration = "WireStepOutcome", tag = "1")]
    pub outcome: i32,
}

/// A response from the server.
#[derive(Clone, PartialEq, prost::Message)]
pub struct Response {
    /// The `id` of the request answered (0 if the request could not be read).
    #[prost(uint64, tag = "1")]
    pub id: u64,
    /// The unit's life-cycle state after the call.
    #[prost(enumeration = "WireLifeCycle", tag = "2")]
    pub life_cycle: i32,
    /// The answer.
    #[prost(oneof = "response::Reply", tags = "10, 11, 12, 13, 14, 15, 16")]
    pub reply: Option<response::Reply>,
}

/// The kinds of [`Response`].
pub mod response {
    /// One answer.
    #[derive(Clone, PartialEq, prost::Oneof)]
    pub enum Reply {
        /// The server's half of the handshake.
        #[prost(message, tag = "10")]
        Hello(super::HelloReply),
        /// The model description.
        #[prost(message, tag = "11")]
        Description(super::WireModelDescription),
        /// The call succeeded and returns nothing.
        #[prost(message, tag = "12")]
        Done(super::Empty),
        /// The values of `get_real`.
        #[prost(message, tag = "13")]
        Values(super::Values),
        /// The outcome of `do_step`.
        #[prost(message, tag = "14")]
        Step(super::StepReply),
        /// The handle of a `get_state` snapshot.
        #[prost(message, tag = "15")]
        State(super::StateHandle),
        /// The call failed.
        #[prost(message, tag = "16")]
        Error(super::WireError),
    }
}

/// [`MbdError::OutOfOrder`] on the wire.
#[derive(Clone, PartialEq, prost::Message)]
pub struct OutOfOrder {
    /// The refused call.
    #[prost(string, tag = "1")]
    pub call: String,
    /// The unit's state.
    #[prost(enumeration = "WireLifeCycle", tag = "2")]
    pub state: i32,
    /// The states in which the call is allowed.
    #[prost(enumeration = "WireLifeCycle", repeated, tag = "3")]
    pub allowed: Vec<i32>,
}

/// [`MbdError::UnknownValueReference`] on the wire.
#[derive(Clone, PartialEq, prost::Message)]
pub struct UnknownValueReference {
    /// The value reference.
    #[prost(uint32, tag = "1")]
    pub value_reference: u32,
}

/// [`MbdError::UnknownVariable`] on the wire.
#[derive(Clone, PartialEq, prost::Message)]
pub struct UnknownVariable {
    /// The model's name.
    #[prost(string, tag = "1")]
    pub model: String,
    /// The name looked up.
    #[prost(string, tag = "2")]
    pub name: String,
}

/// [`MbdError::NotSettable`] on the wire.
#[derive(Clone, PartialEq, prost::Message)]
pub struct NotSettable {
    /// The variable's name.
    #[prost(string, tag = "1")]
    pub name: String,
    /// Its value reference.
    #[prost(uint32, tag = "2")]
    pub value_reference: u32,
    /// Its causality.
    #[prost(enumeration = "WireCausality", tag = "3")]
    pub causality: i32,
    /// Why it cannot be set.
    #[prost(string, tag = "4")]
    pub why: String,
}

/// [`MbdError::LengthMismatch`] on the wire.
#[derive(Clone, PartialEq, prost::Message)]
pub struct LengthMismatch {
    /// The call.
    #[prost(string, tag = "1")]
    pub call: String,
    /// Number of value references.
    #[prost(uint64, tag = "2")]
    pub value_references: u64,
    /// Number of values.
    #[prost(uint64, tag = "3")]
    pub values: u64,
}

/// [`MbdError::InvalidValue`] on the wire.
#[derive(Clone, PartialEq, prost::Message)]
pub struct InvalidValue {
    /// The variable or argument.
    #[prost(string, tag = "1")]
    pub name: String,
    /// The value given.
    #[prost(double, tag = "2")]
    pub value: f64,
    /// What it must be.
    #[prost(string, tag = "3")]
    pub reason: String,
}

/// [`MbdError::TimeMismatch`] on the wire.
#[derive(Clone, PartialEq, prost::Message)]
pub struct TimeMismatch {
    /// The communication point given, s.
    #[prost(double, tag = "1")]
    pub t_s: f64,
    /// The unit's time, s.
    #[prost(double, tag = "2")]
    pub unit_time_s: f64,
}

/// [`MbdError::PastStopTime`] on the wire.
#[derive(Clone, PartialEq, prost::Message)]
pub struct PastStopTime {
    /// End of the step, s.
    #[prost(double, tag = "1")]
    pub end_s: f64,
    /// Stop time, s.
    #[prost(double, tag = "2")]
    pub stop_s: f64,
}

/// [`MbdError::NonFinite`] on the wire.
#[derive(Clone, PartialEq, prost::Message)]
pub struct NonFinite {
    /// Communication point, s.
    #[prost(double, tag = "1")]
    pub t_s: f64,
    /// Step size, s.
    #[prost(double, tag = "2")]
    pub h_s: f64,
}

/// [`MbdError::ForeignState`] on the wire.
#[derive(Clone, PartialEq, prost::Message)]
pub struct ForeignState {
    /// The unit's model name.
    #[prost(string, tag = "1")]
    pub expected: String,
    /// What the snapshot was.
    #[prost(string, tag = "2")]
    pub found: String,
}

/// An error answer: the error's text, whether the server is about to exit, and, for the contract's
/// errors, their fields.
#[derive(Clone, PartialEq, prost::Message)]
pub struct WireError {
    /// The error's `Display` text.
    #[prost(string, tag = "1")]
    pub message: String,
    /// The server is exiting after this answer (a malformed request, a failed handshake, a model
    /// that panicked).
    #[prost(bool, tag = "2")]
    pub fatal: bool,
    /// The structured error; `None` for errors carried only as `message`.
    #[prost(
        oneof = "wire_error::Kind",
        tags = "10, 11, 12, 13, 14, 15, 16, 17, 18, 19"
    )]
    pub kind: Option<wire_error::Kind>,
}

/// The kinds of [`WireError`].
pub mod wire_error {
    /// One [`MbdError`](crate::MbdError) variant.
    #[derive(Clone, PartialEq, prost::Oneof)]
    pub enum Kind {
        /// `OutOfOrder`.
        #[prost(message, tag = "10")]
        OutOfOrder(super::OutOfOrder),
        /// `UnknownValueReference`.
        #[prost(message, tag = "11")]
        UnknownValueReference(super::UnknownValueReference),
        /// `UnknownVariable`.
        #[prost(message, tag = "12")]
        UnknownVariable(super::UnknownVariable),
        /// `NotSettable`.
        #[prost(message, tag = "13")]
        NotSettable(super::NotSettable),
        /// `LengthMismatch`.
        #[prost(message, tag = "14")]
        LengthMismatch(super::LengthMismatch),
        /// `InvalidValue`.
        #[prost(message, tag = "15")]
        InvalidValue(super::InvalidValue),
        /// `TimeMismatch`.
        #[prost(message, tag = "16")]
        TimeMismatch(super::TimeMismatch),
        /// `PastStopTime`.
        #[prost(message, tag = "17")]
        PastStopTime(super::PastStopTime),
        /// `NonFinite`.
        #[prost(message, tag = "18")]
        NonFinite(super::NonFinite),
        /// `ForeignState`.
        #[prost(message, tag = "19")]
        ForeignState(super::ForeignState),
    }
}

// ---------------------------------------------------------------------------------------------
// Conversions.

/// `state` on the wire.
pub fn life_cycle_to_wire(state: LifeCycle) -> WireLifeCycle {
    match state {
        LifeCycle::Instantiated => WireLifeCycle::Instantiated,
        LifeCycle::SetUp => WireLifeCycle::SetUp,
        LifeCycle::Initializing => WireLifeCycle::Initializing,
        LifeCycle::Stepping => WireLifeCycle::Stepping,
        LifeCycle::Terminated => WireLifeCycle::Terminated,
    }
}

/// The [`LifeCycle`] of a wire value, or a description of what is wrong with it.
pub fn life_cycle_from_wire(value: i32) -> Result<LifeCycle, String> {
    match WireLifeCycle::try_from(value) {
        Ok(WireLifeCycle::Instantiated) => Ok(LifeCycle::Instantiated),
        Ok(WireLifeCycle::SetUp) => Ok(LifeCycle::SetUp),
        Ok(WireLifeCycle::Initializing) => Ok(LifeCycle::Initializing),
        Ok(WireLifeCycle::Stepping) => Ok(LifeCycle::Stepping),
        Ok(WireLifeCycle::Terminated) => Ok(LifeCycle::Terminated),
        Ok(WireLifeCycle::Unspecified) | Err(_) => {
            Err(format!("invalid life-cycle state {value} on the wire"))
        }
    }
}

/// `causality` on the wire.
pub fn causality_to_wire(causality: Causality) -> WireCausality {
    match causality {
        Causality::Parameter => WireCausality::Parameter,
        Causality::Input => WireCausality::Input,
        Causality::Output => WireCausality::Output,
        Causality::Local => WireCausality::Local,
    }
}

/// The [`Causality`] of a wire value, or a description of what is wrong with it.
pub fn causality_from_wire(value: i32) -> Result<Causality, String> {
    match WireCausality::try_from(value) {
        Ok(WireCausality::Parameter) => Ok(Causality::Parameter),
        Ok(WireCausality::Input) => Ok(Causality::Input),
        Ok(WireCausality::Output) => Ok(Causality::Output),
        Ok(WireCausality::Local) => Ok(Causality::Local),
        Ok(WireCausality::Unspecified) | Err(_) => {
            Err(format!("invalid causality {value} on the wire"))
        }
    }
}

/// `outcome` on the wire.
pub fn step_outcome_to_wire(outcome: StepOutcome) -> WireStepOutcome {
    match outcome {
        StepOutcome::Ok => WireStepOutcome::Ok,
        StepOutcome::Discard => WireStepOutcome::Discard,
    }
}

/// The [`StepOutcome`] of a wire value, or a description of what is wrong with it.
pub fn step_outcome_from_wire(value: i32) -> Result<StepOutcome, String> {
    match WireStepOutcome::try_from(value) {
        Ok(WireStepOutcome::Ok) => Ok(StepOutcome::Ok),
        Ok(WireStepOutcome::Discard) => Ok(StepOutcome::Discard),
        Ok(WireStepOutcome::Unspecified) | Err(_) => {
            Err(format!("invalid step outcome {value} on the wire"))
        }
    }
}

/// `description` on the wire.
pub fn description_to_wire(description: &ModelDescription) -> WireModelDescription {
    WireModelDescription {
        model_name: description.model_name.clone(),
        variables: description
            .variables
            .iter()
            .map(|v| WireVariable {
                name: v.name.clone(),
                value_reference: v.value_reference,
                causality: causality_to_wire(v.causality) as i32,
                unit: v.unit.clone(),
                start: v.start,
                description: v.description.clone(),
            })
            .collect(),
    }
}

/// The [`ModelDescription`] of a wire description, or a description of what is wrong with it.
pub fn description_from_wire(wire: WireModelDescription) -> Result<ModelDescription, String> {
    let variables = wire
        .variables
        .into_iter()
        .map(|v| {
            let causality = causality_from_wire(v.causality)
                .map_err(|e| format!("variable `{}`: {e}", v.name))?;
            Ok(Variable {
                name: v.name,
                value_reference: v.value_reference,
                causality,
                unit: v.unit,
                start: v.start,
                description: v.description,
            })
        })
        .collect::<Result<Vec<_>, String>>()?;
    Ok(ModelDescription {
        model_name: wire.model_name,
        variables,
    })
}

/// The call names the contract uses in its errors, as `'static` strings for rebuilding them.
const CALL_NAMES: &[&str] = &[
    "setup",
    "enter_initialization",
    "exit_initialization",
    "set_real",
    "get_real",
    "do_step",
    "get_state",
    "set_state",
    "terminate",
];

fn static_call_name(call: &str) -> Option<&'static str> {
    CALL_NAMES.iter().copied().find(|&c| c == call)
}

/// Every set of life-cycle states, in declaration order, indexed by the bit mask of their
/// positions (bit 0 `Instantiated` … bit 4 `Terminated`): the `'static` slices that
/// [`MbdError::OutOfOrder`] holds, rebuilt from the wire. The contract's own lists
/// ([`LifeCycle::SETUP`] …) are all in declaration order, so the rebuilt slices compare equal.
#[rustfmt::skip]
const STATE_SETS: [&[LifeCycle]; 32] = {
    use LifeCycle::{Initializing as N, Instantiated as I, SetUp as S, Stepping as P, Terminated as T};
    [
        &[], &[I], &[S], &[I, S], &[N], &[I, N], &[S, N], &[I, S, N],
        &[P], &[I, P], &[S, P], &[I, S, P], &[N, P], &[I, N, P], &[S, N, P], &[I, S, N, P],
        &[T], &[I, T], &[S, T], &[I, S, T], &[N, T], &[I, N, T], &[S, N, T], &[I, S, N, T],
        &[P, T], &[I, P, T], &[S, P, T], &[I, S, P, T], &[N, P, T], &[I, N, P, T], &[S, N, P, T],
        &[I, S, N, P, T],
    ]
};

fn state_bit(state: LifeCycle) -> usize {
    match state {
        LifeCycle::Instantiated => 0,
        LifeCycle::SetUp => 1,
        LifeCycle::Initializing => 2,
        LifeCycle::Stepping => 3,
        LifeCycle::Terminated => 4,
    }
}

/// `error` on the wire (`fatal` says whether the server exits after sending it).
pub fn error_to_wire(error: &MbdError, fatal: bool) -> WireError {
    use wire_error::Kind;
    let kind = match error {
        MbdError::OutOfOrder {
            call,
            state,
            allowed,
        } => Some(Kind::OutOfOrder(OutOfOrder {
            call: call.to_string(),
            state: life_cycle_to_wire(*state) as i32,
            allowed: allowed
                .iter()
                .map(|&s| life_cycle_to_wire(s) as i32)
                .collect(),
        })),
        MbdError::UnknownValueReference(vr) => {
            Some(Kind::UnknownValueReference(UnknownValueReference {
                value_reference: *vr,
            }))
        }
        MbdError::UnknownVariable { model, name } => Some(Kind::UnknownVariable(UnknownVariable {
            model: model.clone(),
            name: name.clone(),
        })),
        MbdError::NotSettable {
            name,
            value_reference,
            causality,
            why,
        } => Some(Kind::NotSettable(NotSettable {
            name: name.clone(),
            value_reference: *value_reference,
            causality: causality_to_wire(*causality) as i32,
            why: why.clone(),
        })),
        MbdError::LengthMismatch {
            call,
            value_references,
            values,
        } => Some(Kind::LengthMismatch(LengthMismatch {
            call: call.to_string(),
            value_references: *value_references as u64,
            values: *values as u64,
        })),
        MbdError::InvalidValue {
            name,
            value,
            reason,
        } => Some(Kind::InvalidValue(InvalidValue {
            name: name.clone(),
            value: *value,
            reason: reason.clone(),
        })),
        MbdError::TimeMismatch { t_s, unit_time_s } => Some(Kind::TimeMismatch(TimeMismatch {
            t_s: *t_s,
            unit_time_s: *unit_time_s,
        })),
        MbdError::PastStopTime { end_s, stop_s } => Some(Kind::PastStopTime(PastStopTime {
            end_s: *end_s,
            stop_s: *stop_s,
        })),
        MbdError::NonFinite { t_s, h_s } => Some(Kind::NonFinite(NonFinite {
            t_s: *t_s,
            h_s: *h_s,
        })),
        MbdError::ForeignState { expected, found } => Some(Kind::ForeignState(ForeignState {
            expected: expected.clone(),
            found: found.clone(),
        })),
        // Everything else (the errors of a unit that is itself a process client, errors added
        // to the contract later) travels as its text.
        _ => None,
    };
    WireError {
        message: error.to_string(),
        fatal,
        kind,
    }
}

/// The [`MbdError`] a [`WireError`] stands for: the same variant and fields for the contract's
/// errors, [`MbdError::Remote`] with the message for others. `Err` describes a structurally
/// invalid error (an unknown enumeration value), which is a protocol error.
pub fn error_from_wire(wire: WireError) -> Result<MbdError, String> {
    use wire_error::Kind;
    let remote = |message: String| MbdError::Remote { message };
    let Some(kind) = wire.kind else {
        return Ok(remote(wire.message));
    };
    Ok(match kind {
        Kind::OutOfOrder(e) => {
            let state = life_cycle_from_wire(e.state)?;
            let mut mask = 0usize;
            for &s in &e.allowed {
                mask |= 1 << state_bit(life_cycle_from_wire(s)?);
            }
            match static_call_name(&e.call) {
                Some(call) => MbdError::OutOfOrder {
                    call,
                    state,
                    allowed: STATE_SETS[mask],
                },
                None => remote(wire.message),
            }
        }
        Kind::UnknownValueReference(e) => MbdError::UnknownValueReference(e.value_reference),
        Kind::UnknownVariable(e) => MbdError::UnknownVariable {
            model: e.model,
            name: e.name,
        },
        Kind::NotSettable(e) => MbdError::NotSettable {
            name: e.name,
            value_reference: e.value_reference,
            causality: causality_from_wire(e.causality)?,
            why: e.why,
        },
        Kind::LengthMismatch(e) => match static_call_name(&e.call) {
            Some(call) => MbdError::LengthMismatch {
                call,
                value_references: usize::try_from(e.value_references).unwrap_or(usize::MAX),
                values: usize::try_from(e.values).unwrap_or(usize::MAX),
            },
            None => remote(wire.message),
        },
        Kind::InvalidValue(e) => MbdError::InvalidValue {
            name: e.name,
            value: e.value,
            reason: e.reason,
        },
        Kind::TimeMismatch(e) => MbdError::TimeMismatch {
            t_s: e.t_s,
            unit_time_s: e.unit_time_s,
        },
        Kind::PastStopTime(e) => MbdError::PastStopTime {
            end_s: e.end_s,
            stop_s: e.stop_s,
        },
        Kind::NonFinite(e) => MbdError::NonFinite {
            t_s: e.t_s,
            h_s: e.h_s,
        },
        Kind::ForeignState(e) => MbdError::ForeignState {
            expected: e.expected,
            found: e.found,
        },
    })
}

// ---------------------------------------------------------------------------------------------
// Framing.

/// Why a frame could not be read.
#[derive(Debug)]
pub enum FrameError {
    /// The stream ended inside a frame, after `bytes_read` of it (prefix included).
    Truncated {
        /// Bytes of the frame read before the end.
        bytes_read: usize,
    },
    /// The length prefix is not a valid varint.
    BadLength(String),
    /// The announced frame is longer than [`MAX_FRAME_BYTES`].
    TooLong {
        /// The announced length, bytes.
        length: u64,
    },
    /// The frame is not a valid message.
    Decode(prost::DecodeError),
    /// Reading failed.
    Io(std::io::Error),
}

impl std::fmt::Display for FrameError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FrameError::Truncated { bytes_read } => {
                write!(
                    f,
                    "the stream ended inside a frame, after {bytes_read} bytes"
                )
            }
            FrameError::BadLength(e) => write!(f, "invalid frame length prefix: {e}"),
            FrameError::TooLong { length } => write!(
                f,
                "frame of {length} bytes announced, more than the {MAX_FRAME_BYTES} allowed"
            ),
            FrameError::Decode(e) => write!(f, "malformed message: {e}"),
            FrameError::Io(e) => write!(f, "read failed: {e}"),
        }
    }
}

impl std::error::Error for FrameError {}

fn read_byte(input: &mut impl std::io::Read) -> std::io::Result<Option<u8>> {
    let mut b = [0u8; 1];
    loop {
        match input.read(&mut b) {
            Ok(0) => return Ok(None),
            Ok(_) => return Ok(Some(b[0])),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        }
    }
}

/// Reads one length-delimited message; `Ok(None)` at the end of the stream at a frame boundary.
/// Use a buffered `input`: the prefix is read byte by byte.
pub fn read_frame<M: Message + Default>(
    input: &mut impl std::io::Read,
) -> Result<Option<M>, FrameError> {
    let mut prefix = Vec::with_capacity(10);
    loop {
        match read_byte(input).map_err(FrameError::Io)? {
            None if prefix.is_empty() => return Ok(None),
            None => {
                return Err(FrameError::Truncated {
                    bytes_read: prefix.len(),
                })
            }
            Some(b) => {
                prefix.push(b);
                if b & 0x80 == 0 {
                    break;
                }
                if prefix.len() >= 10 {
                    break;
                }
            }
        }
    }
    let length = prost::decode_length_delimiter(&prefix[..])
        .map_err(|e| FrameError::BadLength(e.to_string()))?;
    if length > MAX_FRAME_BYTES {
        return Err(FrameError::TooLong {
            length: length as u64,
        });
    }
    let mut body = vec![0u8; length];
    let mut filled = 0;
    while filled < length {
        match input.read(&mut body[filled..]) {
            Ok(0) => {
                return Err(FrameError::Truncated {
                    bytes_read: prefix.len() + filled,
                })
            }
            Ok(n) => filled += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(FrameError::Io(e)),
        }
    }
    M::decode(&body[..]).map(Some).map_err(FrameError::Decode)
}

/// `message` as one frame (varint length prefix and body).
pub fn encode_frame(message: &impl Message) -> Vec<u8> {
    message.encode_length_delimited_to_vec()
}

/// Up to `max` bytes of `bytes` as an escaped string literal, for error messages.
pub fn show_bytes(bytes: &[u8], max: usize) -> String {
    let shown: String = bytes
        .iter()
        .take(max)
        .flat_map(|&b| std::ascii::escape_default(b))
        .map(char::from)
        .collect();
    if bytes.len() > max {
        format!("\"{shown}\"… ({} bytes)", bytes.len())
    } else {
        format!("\"{shown}\"")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn contract_errors() -> Vec<MbdError> {
        vec![
            MbdError::OutOfOrder {
                call: "do_step",
                state: LifeCycle::Initializing,
                allowed: LifeCycle::DO_STEP,
            },
            MbdError::OutOfOrder {
                call: "terminate",
                state: LifeCycle::Terminated,
                allowed: LifeCycle::TERMINATE,
            },
            MbdError::OutOfOrder {
                call: "get_real",
                state: LifeCycle::SetUp,
                allowed: LifeCycle::GET_REAL,
            },
            MbdError::UnknownValueReference(77),
            MbdError::UnknownVariable {
                model: "m".into(),
                name: "n".into(),
            },
            MbdError::NotSettable {
                name: "x_m".into(),
                value_reference: 200,
                causality: Causality::Output,
                why: "by the master: it is an output".into(),
            },
            MbdError::LengthMismatch {
                call: "get_real",
                value_references: 3,
                values: 2,
            },
            MbdError::InvalidValue {
                name: "mass_kg".into(),
                value: -1.0,
                reason: "must be > 0".into(),
            },
            MbdError::TimeMismatch {
                t_s: 0.5,
                unit_time_s: 0.25,
            },
            MbdError::PastStopTime {
                end_s: 2.0,
                stop_s: 1.0,
            },
            MbdError::NonFinite {
                t_s: 0.1,
                h_s: 1e-3,
            },
            MbdError::ForeignState {
                expected: "a".into(),
                found: "b".into(),
            },
        ]
    }

    #[test]
    fn contract_errors_survive_the_wire() {
        for e in contract_errors() {
            let wire = error_to_wire(&e, false);
            let bytes = encode_frame(&wire);
            let back: WireError = read_frame(&mut &bytes[..]).unwrap().unwrap();
            assert_eq!(error_from_wire(back).unwrap(), e);
        }
    }

    #[test]
    fn every_state_set_is_in_its_slot() {
        for (mask, set) in STATE_SETS.iter().enumerate() {
            let m = set.iter().fold(0, |m, &s| m | 1 << state_bit(s));
            assert_eq!(m, mask);
            assert!(set.windows(2).all(|w| state_bit(w[0]) < state_bit(w[1])));
        }
    }

    #[test]
    fn truncated_and_oversized_frames_are_errors() {
        let bytes = encode_frame(&Hello {
            protocol_version: 1,
            client: "test".into(),
        });
        let cut = &bytes[..bytes.len() - 1];
        assert!(matches!(
            read_frame::<Hello>(&mut &cut[..]),
            Err(FrameError::Truncated { .. })
        ));
        let huge = [0xff, 0xff, 0xff, 0xff, 0x7f];
        assert!(matches!(
            read_frame::<Hello>(&mut &huge[..]),
            Err(FrameError::TooLong { .. })
        ));
        let bad = [0xff; 12];
        assert!(matches!(
            read_frame::<Hello>(&mut &bad[..]),
            Err(FrameError::BadLength(_))
        ));
        assert!(read_frame::<Hello>(&mut &[][..]).unwrap().is_none());
    }
}
