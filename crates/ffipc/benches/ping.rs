//! Client request → response round trip (PING) over iceoryx2 with the server in another
//! thread (its own node), as the daemon's control thread serves it.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use ffipc::{Client, ControlResponse, ControlServer, ServiceNames, Signals, node};

fn ping(c: &mut Criterion) {
    let prefix = format!("ffipc_bench_{}", std::process::id());
    let stop = Arc::new(AtomicBool::new(false));
    let ready = Arc::new(AtomicBool::new(false));
    let server = {
        let (prefix, stop, ready) = (prefix.clone(), stop.clone(), ready.clone());
        std::thread::spawn(move || {
            let (node, _) = node("ffipc-bench-server", Signals::Leave).unwrap();
            let server = ControlServer::new(&node, &ServiceNames::new(&prefix).unwrap()).unwrap();
            ready.store(true, Ordering::Release);
            while !stop.load(Ordering::Acquire) {
                if let Some(r) = server.wait(Duration::from_millis(10)).unwrap() {
                    let resp = ControlResponse::answering(&r.frame);
                    r.respond(&resp).unwrap();
                }
            }
        })
    };
    while !ready.load(Ordering::Acquire) {
        std::thread::sleep(Duration::from_millis(1));
    }
    let client = Client::builder().prefix(&prefix).connect().unwrap();
    c.bench_function("client ping round trip", |b| {
        b.iter(|| client.ping().unwrap())
    });
    // The target is a percentile (p99 ≤ 20 µs): criterion reports means, so time each of
    // 20 000 round trips as well.
    let mut rtt: Vec<u64> = (0..20_000)
        .map(|_| {
            let t = std::time::Instant::now();
            client.ping().unwrap();
            t.elapsed().as_nanos() as u64
        })
        .collect();
    rtt.sort_unstable();
    let pct = |p: f64| rtt[((rtt.len() as f64 * p) as usize).min(rtt.len() - 1)] as f64 / 1000.0;
    println!(
        "client ping round trip percentiles: p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs",
        pct(0.5),
        pct(0.99),
        pct(0.999),
        pct(1.0)
    );
    drop(client);
    stop.store(true, Ordering::Release);
    server.join().unwrap();
}

criterion_group!(benches, ping);
criterion_main!(benches);
