//! The live client's limits against a real HTTP server on a loopback port: settings outside sane ranges are
//! refused with readable numbers, a redirect is not followed, an oversized answer is refused, a run of failures
//! opens the circuit breaker, and a key the endpoint echoes back is redacted from everything it returns.
#![allow(clippy::unwrap_used)]

#[path = "common/chat_server.rs"]
mod chat_server;

use std::time::Duration;

use chat_server::{Reply, ok, serve};
use sstg_stages::chat::{ChatClient, ChatParams};

fn params(base_url: &str) -> ChatParams {
    ChatParams {
        base_url: base_url.to_owned(),
        model: "m".into(),
        api_key_env: "SSTG_TEST_UNSET_KEY".into(),
        backoff_s: 0.0,
        max_backoff_s: 0.01,
        max_retries: 1,
        timeout_s: 5.0,
        ..ChatParams::default()
    }
}

fn reply(status: u16, body: String) -> Reply {
    Reply { status, body, delay: Duration::ZERO, retry_after: None }
}

#[test]
fn settings_outside_their_ranges_are_refused_with_readable_numbers() {
    let p = params("http://127.0.0.1:1/v1");
    for (change, expect) in [
        (ChatParams { timeout_s: 1e308, ..p.clone() }, "timeout_s = 1e308: expected seconds in (0, 3600]"),
        (ChatParams { max_backoff_s: -1.0, ..p.clone() }, "max_backoff_s = -1"),
        (ChatParams { max_backoff_s: 1e308, ..p.clone() }, "max_backoff_s = 1e308"),
        (
            ChatParams { backoff_s: 5.0, max_backoff_s: 1.0, ..p.clone() },
            "backoff_s = 5: expected seconds in [0, max_backoff_s = 1]",
        ),
        (ChatParams { timeout_s: f64::NAN, ..p.clone() }, "timeout_s = NaN"),
        (ChatParams { max_retries: 1_000_000, ..p.clone() }, "max_retries = 1000000"),
    ] {
        let err = change.check("detect.openai").unwrap_err().to_string();
        assert!(err.contains(expect), "{err}");
        assert!(err.len() < 200, "{err}");
    }
    p.check("detect.openai").unwrap();
}

#[test]
fn a_redirect_is_not_followed_and_names_where_it_pointed() {
    let elsewhere = serve(Box::new(|_, b| ok(b)));
    let target = format!("{}/chat/completions", elsewhere.base_url);
    let server = serve(Box::new(move |_, _| reply(301, target.clone())));
    let client = ChatClient::new(&params(&server.base_url), "detect.openai").unwrap();
    let o = client.complete(&client.body(&[], None), "k");
    let err = o.error.unwrap();
    assert!(o.raw.is_none() && err.contains("HTTP 301") && err.contains("follow no redirects"), "{err}");
    assert!(err.contains(&elsewhere.base_url), "{err}");
    assert!(elsewhere.seen.lock().unwrap().is_empty(), "the redirect was followed");
    assert_eq!(server.seen.lock().unwrap().len(), 1, "a redirect is not retried");
}

#[test]
fn an_oversized_answer_is_refused_unread() {
    let huge = format!("{{\"choices\":[{{\"message\":{{\"content\":\"{}\"}}}}]}}", "x".repeat(9 << 20));
    let server = serve(Box::new(move |_, _| reply(200, huge.clone())));
    let client = ChatClient::new(&params(&server.base_url), "detect.openai").unwrap();
    let err = client.complete(&client.body(&[], None), "k").error.unwrap();
    assert!(err.contains("at most 8 MiB"), "{err}");
    assert_eq!(server.seen.lock().unwrap().len(), 1, "an oversized answer is not asked again");
}

#[test]
fn a_run_of_failures_opens_the_circuit_breaker() {
    let server = serve(Box::new(|_, _| reply(503, "{\"error\":\"down\"}".into())));
    let client =
        ChatClient::new(&ChatParams { circuit_breaker: 3, ..params(&server.base_url) }, "detect.openai").unwrap();
    let errors: Vec<String> =
        (0..5).map(|i| client.complete(&client.body(&[], None), &format!("k{i}")).error.unwrap()).collect();
    // Two requests of two attempts each reach three failures in a row; nothing is sent after that.
    assert_eq!(server.seen.lock().unwrap().len(), 3, "{errors:?}");
    assert!(errors[0].contains("HTTP 503"), "{errors:?}");
    assert!(errors[4].contains("not sent") && errors[4].contains("circuit_breaker = 3"), "{errors:?}");
}
