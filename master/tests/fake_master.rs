//! A real `rtrt-worker` binary against a master that does not know the
//! token: the worker refuses it, says why, exits non-zero and never asks
//! for or renders anything.

use std::time::Duration;

use rtrt_proto::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_worker_binary_refuses_a_master_that_cannot_prove_the_token() {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    let fake = tokio::spawn(async move {
        let (mut s, _) = listener.accept().await.unwrap();
        let WorkerMsg::Hello(..) = read_msg::<WorkerMsg, _>(&mut s).await.unwrap() else { panic!("no hello") };
        write_msg(&mut s, &MasterMsg::Challenge { nonce: [1; 32], channel: ChannelMode::Encrypted }).await.unwrap();
        let WorkerMsg::Proof { .. } = read_msg::<WorkerMsg, _>(&mut s).await.unwrap() else { panic!("no proof") };
        // Accepts anyone, proving nothing, then names a scene.
        write_msg(&mut s, &MasterMsg::Accept { worker_id: 1, mac: [0; 32] }).await.unwrap();
        let load = MasterMsg::LoadScene {
            scene_id: 1,
            spec: SceneRef::Obj { rel: "/etc/passwd.obj".into() },
            bundle: None,
            hash: content_hash_builtin("x"),
        };
        let _ = write_msg(&mut s, &load).await;
        // Whatever the worker sends next must not be a request for files.
        let next = tokio::time::timeout(Duration::from_secs(5), read_frame(&mut s)).await;
        assert!(!matches!(next, Ok(Ok(_))), "the worker kept talking to a fake master");
    });
    let out = tokio::process::Command::new(rtrt_tests::bin("rtrt-worker"))
        .args(["--master", &addr, "--threads", "1", "--retry-for", "2"])
        .env("RTRT_TOKEN", "test-token-0123456789abcd")
        .output();
    let out = tokio::time::timeout(Duration::from_secs(30), out).await.unwrap().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("refused the master") && err.contains("prove"), "{err}");
    fake.await.unwrap();
}
