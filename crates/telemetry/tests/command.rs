//! Command request-response round trips in one process.

use std::time::Duration;

use bbr_telemetry::{
    Command, CommandClient, CommandError, CommandResponse, CommandServer, ControllerCode,
    CreateFailure, Trajectory,
};

fn instance(test: &str) -> String {
    format!("test-{test}-{}", std::process::id())
}

/// Answers every pending request on the server, as the daemon would:
/// arm accepted, everything else refused with a reason naming the command.
fn serve(server: &CommandServer, tick: u64) -> usize {
    let mut served = 0;
    while let Some(incoming) = server.receive().expect("server receive") {
        let response = match incoming.command() {
            Ok(Command::Arm) => CommandResponse::accepted(tick),
            Ok(Command::Goto { x_m, y_m }) if x_m.abs() < 1.0 && y_m.abs() < 1.0 => {
                CommandResponse::accepted(tick)
            }
            Ok(Command::Goto { .. }) => CommandResponse::refused(tick, "target out of reach"),
            Ok(other) => CommandResponse::refused(tick, other.kind().name()),
            Err(e) => CommandResponse::refused(tick, &e.to_string()),
        };
        incoming.respond(&response).expect("respond");
        served += 1;
    }
    served
}

#[test]
fn commands_are_answered_accepted_or_refused_with_the_reason() {
    let name = instance("answers");
    let server = CommandServer::create(&name).expect("server");
    let client = CommandClient::create(&name).expect("client");
    assert_eq!(client.service(), format!("bbr/{name}/command"));

    let pending = client.send(&Command::Arm).expect("send arm");
    assert_eq!(serve(&server, 17), 1);
    let r = pending
        .wait_response(Duration::from_secs(2))
        .expect("answer");
    assert!(r.is_accepted());
    assert_eq!(r.tick, 17);
    assert_eq!(r.reason_str(), "");
    drop(pending);

    let pending = client.send(&Command::Reset).expect("send reset");
    serve(&server, 18);
    let r = pending
        .wait_response(Duration::from_secs(2))
        .expect("answer");
    assert!(!r.is_accepted());
    assert_eq!((r.tick, r.reason_str()), (18, "reset"));
    drop(pending);

    let pending = client
        .send(&Command::Goto { x_m: 3.0, y_m: 0.0 })
        .expect("send goto");
    serve(&server, 19);
    let r = pending
        .wait_response(Duration::from_secs(2))
        .expect("answer");
    assert_eq!(r.reason_str(), "target out of reach");
    // A client has at most COMMAND_MAX_ACTIVE_PER_CLIENT requests in flight:
    // the answered ones above are still held (shadowed, not dropped).
    drop(pending);

    // Several outstanding at once, each answered on its own.
    let trajectory = Trajectory::new(&[[0.1, 0.0], [0.2, 0.1]]).expect("trajectory");
    let a = client.send(&Command::Trajectory(trajectory)).expect("send");
    let b = client
        .send(&Command::Controller(ControllerCode::Mpc))
        .expect("send");
    let c = client
        .send(&Command::Goto {
            x_m: 0.5,
            y_m: -0.5,
        })
        .expect("send");
    assert_eq!(serve(&server, 20), 3);
    let timeout = Duration::from_secs(2);
    assert_eq!(
        a.wait_response(timeout).expect("a").reason_str(),
        "trajectory"
    );
    assert_eq!(
        b.wait_response(timeout).expect("b").reason_str(),
        "controller"
    );
    assert!(c.wait_response(timeout).expect("c").is_accepted());
}

#[test]
fn the_server_sees_the_command_as_sent() {
    let name = instance("content");
    let server = CommandServer::create(&name).expect("server");
    let client = CommandClient::create(&name).expect("client");
    let points = [[0.1, -0.2], [0.3, 0.4], [-0.5, 0.6]];
    let sent = Command::Trajectory(Trajectory::new(&points).expect("trajectory"));
    let _pending = client.send(&sent).expect("send");
    let incoming = server.receive().expect("receive").expect("a request");
    assert_eq!(incoming.command(), Ok(sent));
    assert_eq!(incoming.request().point_count, 3);
    assert!(incoming.is_connected());
    assert!(server.receive().expect("receive").is_none());
}

#[test]
fn no_answer_is_a_timeout_and_a_dropped_request_a_disconnection() {
    let name = instance("timeout");
    let server = CommandServer::create(&name).expect("server");
    let client = CommandClient::create(&name).expect("client");

    let pending = client.send(&Command::Disarm).expect("send");
    let err = pending
        .wait_response(Duration::from_millis(50))
        .expect_err("no answer yet");
    assert!(
        matches!(err, CommandError::Timeout { timeout_ms: 50, .. }),
        "{err}"
    );
    assert!(
        err.to_string().contains(&format!("bbr/{name}/command")),
        "{err}"
    );

    // The server drops the request unanswered: the client learns it.
    let incoming = server.receive().expect("receive").expect("the request");
    drop(incoming);
    let err = pending
        .wait_response(Duration::from_secs(2))
        .expect_err("dropped");
    assert!(matches!(err, CommandError::Disconnected { .. }), "{err}");
}

#[test]
fn invalid_commands_are_not_sent() {
    let name = instance("invalid");
    let _server = CommandServer::create(&name).expect("server");
    let client = CommandClient::create(&name).expect("client");
    let err = client
        .send(&Command::Goto {
            x_m: f64::NAN,
            y_m: 0.0,
        })
        .expect_err("NaN");
    assert!(err.to_string().contains("x_m"), "{err}");
}

#[test]
fn without_a_daemon_the_client_says_so() {
    let name = instance("nodaemon");
    let err = CommandClient::create(&name).expect_err("no service");
    assert!(err.is_missing_service(), "{err}");
    assert!(
        matches!(err.source, CreateFailure::RequestResponseOpen(_)),
        "{err}"
    );
    assert!(
        err.to_string().contains(&format!("bbr/{name}/command")),
        "{err}"
    );

    // The service exists but its server has gone.
    let server = CommandServer::create(&name).expect("server");
    let client = CommandClient::create(&name).expect("client");
    drop(server);
    let err = client.send(&Command::Arm).expect_err("no server");
    assert!(matches!(err, CommandError::NoServer { .. }), "{err}");
}

#[test]
fn a_second_server_on_the_same_instance_is_refused() {
    let name = instance("second");
    let _first = CommandServer::create(&name).expect("server");
    let err = CommandServer::create(&name).expect_err("a second server");
    assert!(matches!(err.source, CreateFailure::Server(_)), "{err}");
}
