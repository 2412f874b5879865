//! A daemon with a token configured, over a loopback socket: every route
//! but `GET /v1/health` and the dashboard needs `Authorization: Bearer`;
//! only the browser streams take the token as a query parameter.

mod common;

use common::api::{Api, Checks, TOKEN};

/// A request for every route that gets past authentication (the status it
/// then gets does not matter here).
fn route_request(method: &str, path: &str) -> (String, Option<Vec<u8>>) {
    let path = path.replace("{id}", "1");
    let body = match method {
        "post" | "put" => Some(b"{}".to_vec()),
        _ => None,
    };
    (path, body)
}

/// A request to a route the token guards.
struct Guarded {
    /// The route, in OpenAPI's path syntax.
    route: &'static str,
    method: String,
    path: String,
    ct: Option<&'static str>,
    body: Option<Vec<u8>>,
}

/// Every route the token guards.
fn guarded() -> Vec<Guarded> {
    handd::api::ROUTES
        .iter()
        .filter(|&&(method, path)| {
            (method, path) != ("get", "/v1/health") && !handd::dashboard::is_public(path)
        })
        .map(|&(method, route)| {
            let (path, body) = route_request(method, route);
            Guarded {
                route,
                method: method.to_uppercase(),
                path,
                ct: body.as_ref().map(|_| "application/json"),
                body,
            }
        })
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn health_and_the_dashboard_answer_without_a_token() {
    let d = Api::served("token-open", Some(TOKEN)).await;
    let mut c = Checks::new();
    let a = d.get("/v1/health").await;
    c.status("health without a token", &a, 200);
    // The dashboard's page and assets carry no data: open too.
    for p in ["/", "/dashboard/app.js", "/dashboard/style.css"] {
        let a = d.get(p).await;
        c.status(&format!("GET {p} without a token"), &a, 200);
    }
    d.stop().await;
    c.finish("health_and_the_dashboard_answer_without_a_token");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn health_answers_with_a_wrong_token() {
    let d = Api::served("token-health-wrong", Some(TOKEN)).await;
    let a = d
        .request("GET", "/v1/health", None, None, Some("wrong"))
        .await;
    assert_eq!(a.status, 200, "health with a wrong token: {}", a.body);
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_guarded_route_refuses_a_missing_or_wrong_bearer_token_with_401() {
    let d = Api::served("token-wrong", Some(TOKEN)).await;
    let mut c = Checks::new();
    for Guarded {
        method: m,
        path: p,
        ct,
        body,
        ..
    } in guarded()
    {
        for (label, token) in [
            ("no token", None),
            ("wrong token", Some("0123456789abcdef0124")),
            ("short token", Some("0123456789abcdef012")),
            ("long token", Some("0123456789abcdef01234")),
            ("empty token", Some("")),
        ] {
            let a = d.request(&m, &p, ct, body.clone(), token).await;
            c.err(label, &a, 401, "unauthorized");
        }
    }
    d.stop().await;
    c.finish("every_guarded_route_refuses_a_missing_or_wrong_bearer_token_with_401");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_guarded_route_refuses_a_wrong_query_token_with_401() {
    let d = Api::served("token-wrong-query", Some(TOKEN)).await;
    let mut c = Checks::new();
    for Guarded {
        method: m,
        path: p,
        ct,
        body,
        ..
    } in guarded()
    {
        let a = d
            .request(
                &m,
                &format!("{p}?token=wrong0123456789abcd"),
                ct,
                body,
                None,
            )
            .await;
        c.err("wrong query token", &a, 401, "unauthorized");
    }
    d.stop().await;
    c.finish("every_guarded_route_refuses_a_wrong_query_token_with_401");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_401_names_the_bearer_scheme() {
    let d = Api::served("token-scheme", Some(TOKEN)).await;
    let mut c = Checks::new();
    for Guarded {
        method: m,
        path: p,
        ct,
        body,
        ..
    } in guarded()
    {
        let a = d.raw(&m, &p, ct, body.as_deref().unwrap_or_default()).await;
        c.that(
            a.header("www-authenticate")
                .is_some_and(|h| h.starts_with("Bearer")),
            format!("{m} {p}: 401 names the Bearer scheme"),
        );
    }
    d.stop().await;
    c.finish("a_401_names_the_bearer_scheme");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_guarded_route_gets_past_authentication_with_the_token() {
    let d = Api::served("token-right", Some(TOKEN)).await;
    let mut c = Checks::new();
    for Guarded {
        method: m,
        path: p,
        ct,
        body,
        ..
    } in guarded()
    {
        let a = d.request(&m, &p, ct, body, Some(TOKEN)).await;
        c.that(
            a.status != 401 && a.status < 500,
            format!("{m} {p} with the token: {} {}", a.status, a.body),
        );
    }
    d.stop().await;
    c.finish("every_guarded_route_gets_past_authentication_with_the_token");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_the_token_every_get_route_answers_200() {
    let d = Api::served("token-gets", Some(TOKEN)).await;
    let mut c = Checks::new();
    // /docs may redirect; the WebSocket routes want an upgrade.
    for &(method, path) in handd::api::ROUTES {
        if method != "get" || path.contains('{') {
            continue;
        }
        let a = d.request("GET", path, None, None, Some(TOKEN)).await;
        let ok = a.status == 200
            || (path == "/docs" && (300..400).contains(&a.status))
            || ((path == "/v1/stream" || path == "/foxglove") && a.status == 426);
        c.that(
            ok,
            format!("GET {path} with the token: {} {}", a.status, a.body),
        );
    }
    d.stop().await;
    c.finish("with_the_token_every_get_route_answers_200");
}

/// The token as a query parameter: the browser streams (WebSocket
/// upgrades and SSE) answer as they do with the header; every other route
/// refuses it, naming the header, even with the right token.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn only_the_browser_streams_take_the_token_as_a_query_parameter() {
    let d = Api::served("token-query", Some(TOKEN)).await;
    let mut c = Checks::new();
    let browser_streams = ["/v1/stream", "/foxglove", "/v1/estimates/stream"];
    for Guarded {
        route: path,
        method: m,
        path: p,
        ct,
        body,
    } in guarded()
    {
        let sep = if p.contains('?') { '&' } else { '?' };
        let with_header = d.request(&m, &p, ct, body.clone(), Some(TOKEN)).await;
        let with_query = d
            .request(&m, &format!("{p}{sep}token={TOKEN}"), ct, body, None)
            .await;
        if m == "GET" && browser_streams.contains(&path) {
            c.that(
                with_query.status != 401 && with_query.status == with_header.status,
                format!(
                    "{m} {p}?token=: {} {} (with the header: {})",
                    with_query.status, with_query.body, with_header.status
                ),
            );
        } else {
            c.err(&format!("{m} {p}?token="), &with_query, 401, "unauthorized");
            let message = with_query.json()["error"]["message"]
                .as_str()
                .unwrap_or_default()
                .to_string();
            c.that(
                message.contains("Authorization: Bearer"),
                format!("{m} {p}?token=: the 401 names the header: {message:?}"),
            );
        }
    }
    d.stop().await;
    c.finish("only_the_browser_streams_take_the_token_as_a_query_parameter");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_query_token_is_refused_with_401_on_a_post() {
    let d = Api::served("token-query-post", Some(TOKEN)).await;
    let a = d
        .request(
            "POST",
            &format!("/v1/jobs?token={TOKEN}"),
            Some("application/json"),
            Some(br#"{"kind":"tare","duration_s":0.2}"#.to_vec()),
            None,
        )
        .await;
    let problem = a.error_problem(401, "unauthorized");
    assert!(problem.is_none(), "POST /v1/jobs?token=: {problem:?}");
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_query_token_is_refused_with_401_off_the_streams_even_with_the_header() {
    let d = Api::served("token-query-and-header", Some(TOKEN)).await;
    let a = d
        .request(
            "GET",
            &format!("/v1/hand?token={TOKEN}"),
            None,
            None,
            Some(TOKEN),
        )
        .await;
    let problem = a.error_problem(401, "unauthorized");
    assert!(
        problem.is_none(),
        "GET /v1/hand?token= with the header: {problem:?}"
    );
    d.stop().await;
}

/// The server once took a query token when the query held other
/// parameters too.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_query_token_is_refused_with_401_whatever_else_the_query_holds() {
    let t = Api::served("token-query-filters", Some(TOKEN)).await;
    let mut c = Checks::new();
    let a = t.get(&format!("/v1/jobs?token={TOKEN}")).await;
    c.status("GET /v1/jobs?token=", &a, 401);
    let a = t.get(&format!("/v1/jobs?limit=5&token={TOKEN}")).await;
    c.status("GET /v1/jobs?limit=5&token=", &a, 401);
    t.stop().await;
    c.finish("a_query_token_is_refused_with_401_whatever_else_the_query_holds");
}
