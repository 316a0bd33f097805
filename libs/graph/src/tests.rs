use super::*;
use clap::Parser;
use feelforce_node::{NodeDef, Port};
use feelforce_schemas::{ForceSample, ForceUnit, Header};

/// A source: one force sample per tick, `FF_COUNT_N` of them, then it ends.
#[derive(Debug, Parser)]
struct CountCfg {
    #[arg(long, env = "FF_COUNT_N", default_value_t = 3)]
    n: u32,
}
struct Count {
    left: u32,
}
impl Node for Count {
    fn on_input(
        &mut self,
        ctx: &mut Ctx,
        _input: &str,
        _msg: &Message,
    ) -> feelforce_node::Result<Flow> {
        if self.left == 0 {
            return Ok(Flow::Stop);
        }
        self.left -= 1;
        ctx.send(
            "force",
            &ForceSample {
                header: Header::new(ctx.now_ns(), "f"),
                force: self.left as f64,
                unit: ForceUnit::RawNorm,
            },
        )?;
        Ok(Flow::Continue)
    }
}
impl NodeDef for Count {
    type Config = CountCfg;
    const NAME: &'static str = "ff-count";
    const ABOUT: &'static str = "test source";
    fn inputs() -> Vec<Port> {
        vec![Port::timer("tick", "")]
    }
    fn outputs() -> Vec<Port> {
        vec![Port::of::<ForceSample>("force", "")]
    }
    fn build(cfg: CountCfg) -> feelforce_node::Result<Self> {
        Ok(Count { left: cfg.n })
    }
}

/// A sink that keeps what it got (in a shared log) and ends when its input closes.
#[derive(Debug, Parser)]
struct LogCfg {}
struct Log {
    log: std::sync::Arc<std::sync::Mutex<Vec<String>>>,
}
impl Node for Log {
    fn on_input(
        &mut self,
        ctx: &mut Ctx,
        input: &str,
        msg: &Message,
    ) -> feelforce_node::Result<Flow> {
        let f: ForceSample = msg.decode(input)?;
        self.log
            .lock()
            .unwrap()
            .push(format!("{} {input} {}", ctx.now_ns(), f.force));
        Ok(Flow::Continue)
    }
    fn finish(&mut self, _ctx: &mut Ctx) -> feelforce_node::Result<()> {
        self.log.lock().unwrap().push("end".into());
        Ok(())
    }
}

struct Reg {
    log: std::sync::Arc<std::sync::Mutex<Vec<String>>>,
}
impl Registry for Reg {
    fn spec(&self, name: &str) -> Option<Spec> {
        match name {
            "ff-count" => Some(Count::spec()),
            "ff-log" => Some(Spec {
                name: "ff-log",
                about: "",
                inputs: vec![Port::of::<ForceSample>("force", "")],
                any_inputs: None,
                outputs: vec![],
                any_outputs: None,
                source: false,
                env: vec![feelforce_node::EnvVar::process("FF_LOG_PROCESS_ONLY", "")],
            }),
            _ => None,
        }
    }
    fn build(
        &self,
        name: &str,
        env: &Env,
        base: &Path,
    ) -> Option<feelforce_node::Result<Box<dyn Node>>> {
        match name {
            "ff-count" => Some(Count::from_env(env, base).map(|n| Box::new(n) as Box<dyn Node>)),
            "ff-log" => Some(Ok(Box::new(Log {
                log: self.log.clone(),
            }))),
            _ => None,
        }
    }
}

const FLOW: &str = "
nodes:
  - id: count
    path: ff-count
    build: cargo build -p x   # kept as it was
    inputs:
      tick: dora/timer/millis/10
    outputs: [force]
    env:
      FF_COUNT_N: 3
  - id: log
    path: target/debug/ff-log
    inputs:
      force: { source: count/force, queue_size: 1, queue_policy: drop_oldest }
";

fn reg() -> Reg {
    Reg {
        log: Default::default(),
    }
}

#[test]
fn a_file_runs_in_simulated_time_and_ends_when_its_nodes_do() {
    let flow = Dataflow::parse(FLOW, Path::new("/flows/f.yml")).unwrap();
    let r = reg();
    let report = run(
        &flow,
        &r,
        RunOptions {
            max_time_ns: 10_000_000_000,
            tap: None,
        },
    )
    .unwrap();
    assert_eq!(
        *r.log.lock().unwrap(),
        ["0 force 2", "10000000 force 1", "20000000 force 0", "end"]
    );
    assert!(!report.timed_out);
    assert_eq!(report.end_ns, 30_000_000);
}

#[test]
fn overlays_change_what_runs_and_the_yaml_round_trips() {
    let mut flow = Dataflow::parse(FLOW, Path::new("f.yml")).unwrap();
    flow.set_env("count", "FF_COUNT_N", "1").unwrap();
    let again = Dataflow::parse(&flow.to_yaml(), Path::new("f.yml")).unwrap();
    assert_eq!(again, flow);
    assert!(again.to_yaml().contains("build: cargo build -p x"));
    let r = reg();
    run(
        &again,
        &r,
        RunOptions {
            max_time_ns: 1_000_000_000,
            tap: None,
        },
    )
    .unwrap();
    assert_eq!(*r.log.lock().unwrap(), ["0 force 0", "end"]);
    let e = flow.set_env("nope", "X", "1").unwrap_err().to_string();
    assert!(e.contains("nope") && e.contains("count, log"), "{e}");
    flow.strip_build();
    assert!(!flow.to_yaml().contains("build:"));
    flow.remove_node("count").unwrap();
    assert!(flow.node("log").unwrap().inputs.is_empty());
}

#[test]
fn misspelled_keys_are_errors_naming_file_node_and_key() {
    let r = reg();
    let base = Dataflow::parse(FLOW, Path::new("flows/f.yml")).unwrap();
    let check = |f: &Dataflow| f.check(&|n| r.spec(n)).map_err(|e| e.to_string());
    // each case: the file edited as types, as a user's typo would leave it
    let edit = |change: &dyn Fn(&mut Dataflow)| {
        let mut f = base.clone();
        change(&mut f);
        check(&f).unwrap_err()
    };
    let source = |f: &mut Dataflow, to: &str| {
        let log = f.nodes.iter_mut().find(|n| n.id == "log").unwrap();
        log.inputs
            .insert("force".into(), InputDecl::Short(to.into()));
    };
    assert!(check(&base).is_ok());
    let e = edit(&|f| {
        f.remove_env("count", "FF_COUNT_N").unwrap();
        f.set_env("count", "FF_COUNT_NN", "3").unwrap();
    });
    assert!(
        e.contains("flows/f.yml")
            && e.contains("`count`")
            && e.contains("env.FF_COUNT_NN")
            && e.contains("did you mean FF_COUNT_N"),
        "{e}"
    );
    let e = edit(&|f| {
        let log = f.nodes.iter_mut().find(|n| n.id == "log").unwrap();
        let d = log.inputs.remove("force").unwrap();
        log.inputs.insert("forse".into(), d);
    });
    assert!(
        e.contains("inputs.forse") && e.contains("its inputs: force"),
        "{e}"
    );
    let e = edit(&|f| source(f, "count/forces"));
    assert!(e.contains("no output `forces`"), "{e}");
    let e = edit(&|f| source(f, "counter/force"));
    assert!(e.contains("no node `counter`"), "{e}");
    let e = edit(&|f| source(f, "dora/timer/millis/5"));
    assert!(e.contains("takes `force`"), "{e}");
    let e = edit(&|f| f.nodes[0].outputs.push("extra".into()));
    assert!(e.contains("outputs.extra"), "{e}");
    let e = edit(&|f| {
        let log = f.nodes.iter_mut().find(|n| n.id == "log").unwrap();
        log.inputs.insert(
            "force".into(),
            InputDecl::Long {
                source: "count/force".into(),
                queue_size: Some(1),
                queue_policy: Some("drop_newest".into()),
                extra: Default::default(),
            },
        );
    });
    assert!(e.contains("queue_policy"), "{e}");
    let e = Dataflow::parse("nodes: [{id: a}, {id: a}]", Path::new("f.yml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("two nodes"), "{e}");
    let e = Dataflow::parse("nodes: 3", Path::new("f.yml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("not a dora dataflow"), "{e}");
}

#[test]
fn timers_parse() {
    assert_eq!(
        Source::parse("dora/timer/millis/10"),
        Ok(Source::Timer(10_000_000))
    );
    assert_eq!(
        Source::parse("dora/timer/secs/2"),
        Ok(Source::Timer(2_000_000_000))
    );
    assert_eq!(
        Source::parse("dora/timer/hz/100"),
        Ok(Source::Timer(10_000_000))
    );
    assert!(Source::parse("dora/timer/millis/0").is_err());
    assert!(Source::parse("nodeonly").is_err());
}

/// A variable a node reads from the process environment cannot differ per node in one
/// process: a YAML value other than the process's is an error naming the file, the node and
/// the key, and what to do.
#[test]
fn a_process_variable_in_the_yaml_must_match_the_process() {
    let text = format!("{FLOW}    env:\n      FF_LOG_PROCESS_ONLY: /elsewhere/lib.so\n");
    let flow = Dataflow::parse(&text, Path::new("/flows/edited.yml")).unwrap();
    let options = RunOptions {
        max_time_ns: 1_000_000_000,
        tap: None,
    };
    let e = run(&flow, &reg(), options).err().unwrap().to_string();
    assert!(
        e.contains("edited.yml")
            && e.contains("`log`")
            && e.contains("env.FF_LOG_PROCESS_ONLY")
            && e.contains("export FF_LOG_PROCESS_ONLY=/elsewhere/lib.so"),
        "{e}"
    );
}
