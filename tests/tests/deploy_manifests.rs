//! Keeps the deployment files in step with the binaries and with each other, so that none of
//! them rots silently: `deploy/images.env`, `deploy/docker-compose.yml`, the Dockerfiles and
//! `deploy/build_images.sh`, and the Kubernetes manifests of `deploy/k8s/` (kustomize).
//!
//! Checked: image names and tags (the workspace version); every learner flag, actor variable
//! and `gait status` flag they use (against the `--help` of the built binaries); the gRPC and
//! metrics ports end to end (listen address, published and container ports, Service, probes,
//! Prometheus annotation, the actors' learner URL); the experiment config and run directory
//! (ConfigMap copy, mount paths, volume); the Secret, the probe's service name (proto), the
//! learner's update strategy and the overlay. Only files are parsed and `--help` is run: no
//! docker, no cluster.

mod common;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

use yaml_rust2::{Yaml, YamlLoader};

const COMPOSE: &str = "deploy/docker-compose.yml";
const IMAGES_ENV: &str = "deploy/images.env";
const DOCKERFILE_LEARNER: &str = "deploy/Dockerfile.learner";
const DOCKERFILE_ACTOR: &str = "deploy/Dockerfile.actor";
const BUILD_IMAGES: &str = "deploy/build_images.sh";
const K8S_BASE: &str = "deploy/k8s/base";
const OVERLAY: &str = "deploy/k8s/overlays/actors-8/kustomization.yaml";
const LEARNER: &str = "gait-learner";
const ACTOR: &str = "gait-actor";

// ---- files ------------------------------------------------------------------------------------

/// A file of the repository as text (`rel` relative to the root).
fn read(rel: &str) -> String {
    std::fs::read_to_string(common::repo_root().join(rel))
        .unwrap_or_else(|e| panic!("{rel}: cannot read it: {e}"))
}

/// The YAML documents of a file.
fn yaml_documents(rel: &str) -> Vec<Node> {
    YamlLoader::load_from_str(&read(rel))
        .unwrap_or_else(|e| panic!("{rel}: not valid YAML: {e}"))
        .into_iter()
        .filter(|doc| !doc.is_null())
        .map(|yaml| Node::new(rel, yaml))
        .collect()
}

/// The single YAML document of a file.
fn yaml_file(rel: &str) -> Node {
    let mut documents = yaml_documents(rel);
    assert_eq!(documents.len(), 1, "{rel}: expected one YAML document");
    documents.remove(0)
}

/// A YAML node with where it came from (file and path), for assertion messages.
#[derive(Clone, Debug)]
struct Node {
    file: String,
    path: String,
    yaml: Yaml,
}

impl Node {
    fn new(file: &str, yaml: Yaml) -> Self {
        Self {
            file: file.to_string(),
            path: String::new(),
            yaml,
        }
    }

    /// "file: path" for messages.
    fn place(&self) -> String {
        format!(
            "{}: {}",
            self.file,
            if self.path.is_empty() {
                "(root)"
            } else {
                &self.path
            }
        )
    }

    fn child(&self, step: &str, yaml: Yaml) -> Self {
        let path = if self.path.is_empty() {
            step.to_string()
        } else {
            format!("{}.{step}", self.path)
        };
        Self {
            file: self.file.clone(),
            path,
            yaml,
        }
    }

    /// The value of a mapping key (or a sequence index given as digits), if present.
    fn get(&self, key: &str) -> Option<Node> {
        let yaml = match (&self.yaml, key.parse::<usize>()) {
            (Yaml::Array(_), Ok(index)) => &self.yaml[index],
            _ => &self.yaml[key],
        };
        (!yaml.is_badvalue()).then(|| self.child(key, yaml.clone()))
    }

    /// The value of a mapping key (or sequence index); panics naming the field when absent.
    fn at(&self, key: &str) -> Node {
        self.get(key)
            .unwrap_or_else(|| panic!("{}: {key} is missing", self.place()))
    }

    /// `at` along a dotted path (`spec.template.spec`).
    fn path(&self, dotted: &str) -> Node {
        dotted
            .split('.')
            .fold(self.clone(), |node, key| node.at(key))
    }

    /// The elements of a sequence.
    fn items(&self) -> Vec<Node> {
        let array = self
            .yaml
            .as_vec()
            .unwrap_or_else(|| panic!("{}: expected a list", self.place()));
        array
            .iter()
            .enumerate()
            .map(|(i, yaml)| self.child(&i.to_string(), yaml.clone()))
            .collect()
    }

    /// The element of a sequence whose `name` is `name` (containers, ports, env, volumes).
    fn named(&self, name: &str) -> Node {
        self.items()
            .into_iter()
            .find(|item| {
                item.get("name")
                    .is_some_and(|n| n.yaml.as_str() == Some(name))
            })
            .map(|item| Node {
                path: format!("{}[name={name}]", self.path),
                ..item
            })
            .unwrap_or_else(|| panic!("{}: no entry named '{name}'", self.place()))
    }

    /// The keys of a mapping.
    fn keys(&self) -> Vec<String> {
        let hash = self
            .yaml
            .as_hash()
            .unwrap_or_else(|| panic!("{}: expected a mapping", self.place()));
        hash.keys()
            .map(|k| scalar(k).unwrap_or_else(|| panic!("{}: odd key {k:?}", self.place())))
            .collect()
    }

    /// A string value.
    fn str(&self) -> String {
        self.yaml
            .as_str()
            .unwrap_or_else(|| panic!("{}: expected a string, found {:?}", self.place(), self.yaml))
            .to_string()
    }

    /// A scalar (string or number) as text.
    fn text(&self) -> String {
        scalar(&self.yaml)
            .unwrap_or_else(|| panic!("{}: expected a scalar, found {:?}", self.place(), self.yaml))
    }

    /// A port: a number, or a string of digits (annotations).
    fn port(&self) -> u16 {
        port_number(&self.text(), &self.place())
    }

    /// A list of strings.
    fn strings(&self) -> Vec<String> {
        self.items().iter().map(Node::str).collect()
    }
}

fn scalar(yaml: &Yaml) -> Option<String> {
    match yaml {
        Yaml::String(s) | Yaml::Real(s) => Some(s.clone()),
        Yaml::Integer(i) => Some(i.to_string()),
        Yaml::Boolean(b) => Some(b.to_string()),
        _ => None,
    }
}

fn port_number(text: &str, place: &str) -> u16 {
    text.parse()
        .unwrap_or_else(|_| panic!("{place}: '{text}' is not a port"))
}

// ---- compose, Docker, the build script ------------------------------------------------------

/// docker-compose.yml.
fn compose() -> Node {
    yaml_file(COMPOSE)
}

/// A compose service.
fn service(name: &str) -> Node {
    compose().path("services").at(name)
}

/// `${VAR:-default}` → `default` everywhere in `text` (what compose does with VAR unset).
fn substitute_defaults(text: &str) -> String {
    let mut out = String::new();
    let mut rest = text;
    while let Some(start) = rest.find("${") {
        out.push_str(&rest[..start]);
        let end = rest[start..]
            .find('}')
            .map(|e| start + e)
            .expect("a closing brace");
        let inner = &rest[start + 2..end];
        out.push_str(inner.split_once(":-").map_or("", |(_, default)| default));
        rest = &rest[end + 1..];
    }
    out + rest
}

/// The default of a value that must read exactly `${var:-default}`.
fn compose_default(node: &Node, var: &str) -> String {
    let text = node.str();
    text.strip_prefix(&format!("${{{var}:-"))
        .and_then(|t| t.strip_suffix('}'))
        .unwrap_or_else(|| panic!("{}: expected ${{{var}:-...}}, found '{text}'", node.place()))
        .to_string()
}

/// The compose learner's command with the defaults of its variables.
fn compose_learner_command() -> Vec<String> {
    service("learner")
        .at("command")
        .strings()
        .iter()
        .map(|a| substitute_defaults(a))
        .collect()
}

/// The `KEY=VALUE` lines of deploy/images.env.
fn images_env(key: &str) -> String {
    read(IMAGES_ENV)
        .lines()
        .filter(|line| !line.trim_start().starts_with('#'))
        .find_map(|line| line.strip_prefix(&format!("{key}=")))
        .unwrap_or_else(|| panic!("{IMAGES_ENV}: no {key}="))
        .trim()
        .to_string()
}

/// The tag of `docker build ... -t TAG` in a Dockerfile's header comment.
fn dockerfile_tag(rel: &str) -> String {
    let text = read(rel);
    let line = text
        .lines()
        .take_while(|line| line.starts_with('#'))
        .find(|line| line.contains("docker build"))
        .unwrap_or_else(|| panic!("{rel}: no `docker build` in the header comment"));
    let words: Vec<&str> = line.split_whitespace().collect();
    let at = words
        .iter()
        .position(|w| *w == "-t")
        .unwrap_or_else(|| panic!("{rel}: `docker build` without -t"));
    words
        .get(at + 1)
        .unwrap_or_else(|| panic!("{rel}: -t without a tag"))
        .to_string()
}

/// The JSON array of an exec-form instruction (`CMD [...]`) in `text`, first occurrence.
fn exec_form(text: &str, instruction: &str, place: &str) -> Vec<String> {
    let start = text
        .find(&format!("{instruction} ["))
        .unwrap_or_else(|| panic!("{place}: no {instruction} [...]"));
    let json = &text[start + instruction.len() + 1..];
    let end = json
        .find(']')
        .unwrap_or_else(|| panic!("{place}: {instruction} without ]"));
    serde_json::from_str(&json[..=end])
        .unwrap_or_else(|e| panic!("{place}: {instruction} is not a JSON array: {e}"))
}

/// The learner image's CMD in Dockerfile.learner and in build_images.sh (its `docker import`).
fn learner_cmds() -> [(&'static str, Vec<String>); 2] {
    [
        (
            DOCKERFILE_LEARNER,
            exec_form(&read(DOCKERFILE_LEARNER), "CMD", DOCKERFILE_LEARNER),
        ),
        (
            BUILD_IMAGES,
            exec_form(&read(BUILD_IMAGES), "CMD", BUILD_IMAGES),
        ),
    ]
}

/// The ports of `EXPOSE` in `text`.
fn exposed_ports(text: &str, place: &str) -> BTreeSet<u16> {
    let line = text
        .lines()
        .find(|l| l.contains("EXPOSE "))
        .unwrap_or_else(|| panic!("{place}: no EXPOSE"));
    // In build_images.sh the instruction is one quoted `--change` among others.
    let ports = line
        .split("EXPOSE ")
        .nth(1)
        .unwrap()
        .split('\'')
        .next()
        .unwrap();
    ports
        .split_whitespace()
        .map(|p| port_number(p, place))
        .collect()
}

// ---- Kubernetes -----------------------------------------------------------------------------

/// The base's kustomization.yaml.
fn kustomization() -> Node {
    yaml_file(&format!("{K8S_BASE}/kustomization.yaml"))
}

/// Every object of the base's resources.
fn k8s_objects() -> Vec<Node> {
    kustomization()
        .at("resources")
        .strings()
        .iter()
        .flat_map(|file| yaml_documents(&format!("{K8S_BASE}/{file}")))
        .collect()
}

/// The object of `kind` named `name` among the base's resources, its path named after both.
fn k8s_object(kind: &str, name: &str) -> Node {
    k8s_objects()
        .into_iter()
        .find(|o| o.at("kind").str() == kind && o.path("metadata.name").str() == name)
        .map(|o| Node {
            path: format!("{kind} {name}"),
            ..o
        })
        .unwrap_or_else(|| {
            panic!("{K8S_BASE}: no {kind} '{name}' among the kustomization's resources")
        })
}

/// The single container of a Deployment.
fn container(deployment: &str) -> Node {
    let containers = k8s_object("Deployment", deployment)
        .path("spec.template.spec.containers")
        .items();
    assert_eq!(
        containers.len(),
        1,
        "{K8S_BASE}: Deployment {deployment}: expected one container"
    );
    containers[0].clone()
}

/// The learner's args.
fn k8s_learner_args() -> Vec<String> {
    container(LEARNER).at("args").strings()
}

/// A plain `value:` of a container's env.
fn env_value(container: &Node, name: &str) -> String {
    container.at("env").named(name).at("value").str()
}

/// A containerPort by port name.
fn container_port(container: &Node, name: &str) -> u16 {
    container.at("ports").named(name).at("containerPort").port()
}

/// The mountPath of a container's mount of the volume `volume`.
fn mount_path(container: &Node, volume: &str) -> String {
    container
        .at("volumeMounts")
        .named(volume)
        .at("mountPath")
        .str()
}

// ---- arguments, URLs, binaries --------------------------------------------------------------

/// The `--flag`s of an argument list (`--flag=value` counts as `--flag`).
fn flags(args: &[String]) -> Vec<String> {
    args.iter()
        .filter(|a| a.starts_with("--"))
        .map(|a| a.split('=').next().unwrap().to_string())
        .collect()
}

/// The value after `flag` in an argument list.
fn flag_value(args: &[String], flag: &str, place: &str) -> String {
    let at = args
        .iter()
        .position(|a| a == flag)
        .unwrap_or_else(|| panic!("{place}: no {flag} in {args:?}"));
    args.get(at + 1)
        .unwrap_or_else(|| panic!("{place}: {flag} without a value"))
        .clone()
}

/// The port of `HOST:PORT`.
fn address_port(address: &str, place: &str) -> u16 {
    let port = address
        .rsplit_once(':')
        .unwrap_or_else(|| panic!("{place}: '{address}' has no port"))
        .1;
    port_number(port, place)
}

/// The host and port of `http://HOST:PORT` (or https).
fn url_host_port(url: &str, place: &str) -> (String, u16) {
    let rest = url
        .strip_prefix("http://")
        .or_else(|| url.strip_prefix("https://"))
        .unwrap_or_else(|| panic!("{place}: '{url}' is not http://HOST:PORT"));
    let (host, port) = rest
        .trim_end_matches('/')
        .rsplit_once(':')
        .unwrap_or_else(|| panic!("{place}: '{url}' has no port"));
    (host.to_string(), port_number(port, place))
}

/// A built binary of the workspace (`gait` and the two beside it).
fn binary(name: &str) -> PathBuf {
    common::gait().with_file_name(name)
}

/// The `--help` of a built binary, with no GAIT_* variable of this process showing in it.
fn help(name: &str, subcommand: &[&str]) -> String {
    let mut command = Command::new(binary(name));
    command.args(subcommand).arg("--help");
    for (key, _) in std::env::vars_os() {
        if key.to_string_lossy().starts_with("GAIT_") {
            command.env_remove(key);
        }
    }
    let output = command
        .output()
        .unwrap_or_else(|e| panic!("{name} --help does not start: {e}"));
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    assert!(
        output.status.success(),
        "{name} {subcommand:?} --help failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    stdout
}

/// The long options a `--help` lists.
fn help_flags(help: &str) -> BTreeSet<String> {
    help.split_whitespace()
        .map(|w| w.trim_end_matches(','))
        .filter(|w| w.starts_with("--"))
        .map(|w| w.split('=').next().unwrap().to_string())
        .collect()
}

/// Whether a `--help` shows the variable `name` (clap: `[env: NAME=value]` or `[env: NAME]`).
fn help_has_env(help: &str, name: &str) -> bool {
    let marker = format!("[env: {name}");
    help.match_indices(&marker)
        .any(|(at, _)| matches!(help[at + marker.len()..].chars().next(), Some('=' | ']')))
}

/// The GAIT_* variables of a compose service's environment.
fn compose_gait_env(service_name: &str) -> Vec<String> {
    service(service_name)
        .at("environment")
        .keys()
        .into_iter()
        .filter(|k| k.starts_with("GAIT_"))
        .collect()
}

/// The GAIT_* variables of a k8s container's env.
fn k8s_gait_env(container: &Node) -> Vec<String> {
    container
        .at("env")
        .items()
        .iter()
        .map(|e| e.at("name").str())
        .filter(|k| k.starts_with("GAIT_"))
        .collect()
}

// ---- the checks -----------------------------------------------------------------------------

#[test]
fn images_are_the_tagged_workspace_version_everywhere() {
    let manifest: toml::Table = read("Cargo.toml").parse().expect("Cargo.toml parses");
    let version = manifest["workspace"]["package"]["version"]
        .as_str()
        .expect("Cargo.toml: [workspace.package] version");
    for (var, deployment, compose_service, dockerfile) in [
        ("GAIT_LEARNER_IMAGE", LEARNER, "learner", DOCKERFILE_LEARNER),
        ("GAIT_ACTOR_IMAGE", ACTOR, "actor", DOCKERFILE_ACTOR),
    ] {
        let image = images_env(var);
        let tag = image.rsplit_once(':').map(|(_, t)| t);
        assert_eq!(
            tag,
            Some(version),
            "{IMAGES_ENV}: {var}={image}: the tag must be the workspace version {version}"
        );
        let compose_image = compose_default(&service(compose_service).at("image"), var);
        assert_eq!(
            compose_image, image,
            "{COMPOSE}: services.{compose_service}.image: default differs from {IMAGES_ENV} {var}"
        );
        let k8s = container(deployment).at("image");
        assert_eq!(
            k8s.str(),
            image,
            "{}: differs from {IMAGES_ENV} {var}",
            k8s.place()
        );
        assert_eq!(
            dockerfile_tag(dockerfile),
            image,
            "{dockerfile}: header `docker build -t` differs from {IMAGES_ENV} {var}"
        );
    }
    assert!(
        read(BUILD_IMAGES).contains("source deploy/images.env"),
        "{BUILD_IMAGES}: must take its tags from {IMAGES_ENV}"
    );
}

#[test]
#[allow(
    clippy::too_many_lines,
    reason = "a list of every flag and variable the manifests name, each checked against the binaries"
)]
fn flags_and_variables_exist_in_the_binaries() {
    let learner_help = help_flags(&help(LEARNER, &[]));
    let mut learner_commands = vec![
        (
            format!("{COMPOSE}: services.learner.command"),
            compose_learner_command(),
        ),
        (
            format!("{K8S_BASE}: Deployment {LEARNER} args"),
            k8s_learner_args(),
        ),
    ];
    learner_commands.extend(learner_cmds().map(|(file, cmd)| (format!("{file}: CMD"), cmd)));
    for (place, args) in &learner_commands {
        for flag in flags(args) {
            assert!(
                learner_help.contains(&flag),
                "{place}: {flag} is not an option of `gait-learner --help`"
            );
        }
    }
    let [(dockerfile, dockerfile_cmd), (script, script_cmd)] = learner_cmds();
    assert_eq!(
        dockerfile_cmd, script_cmd,
        "{dockerfile} CMD and {script} CMD must make the same image"
    );

    let actor_help = help(ACTOR, &[]);
    let actor_env = [
        (
            format!("{COMPOSE}: services.actor.environment"),
            compose_gait_env("actor"),
        ),
        (
            format!("{K8S_BASE}: Deployment {ACTOR} env"),
            k8s_gait_env(&container(ACTOR)),
        ),
    ];
    for (place, names) in &actor_env {
        assert!(!names.is_empty(), "{place}: no GAIT_* variable");
        for name in names {
            assert!(
                help_has_env(&actor_help, name),
                "{place}: {name} is not an `[env: ...]` of `gait-actor --help`"
            );
        }
    }
    // The learner reads its variables (GAIT_TOKEN) in its config, not through clap.
    let learner_sources = read("learner/src/config.rs");
    for name in compose_gait_env("learner")
        .into_iter()
        .chain(k8s_gait_env(&container(LEARNER)))
    {
        assert!(
            learner_sources.contains(&format!("\"{name}\"")),
            "learner env {name} (compose/k8s) is not read by learner/src/config.rs"
        );
    }

    let healthcheck = service("learner").path("healthcheck.test").strings();
    assert_eq!(
        healthcheck[..3],
        ["CMD", "gait", "status"],
        "{COMPOSE}: services.learner.healthcheck.test must run `gait status`"
    );
    let status_help = help_flags(&help("gait", &["status"]));
    for flag in flags(&healthcheck)
        .into_iter()
        .chain(["--learner".into(), "--health".into()])
    {
        assert!(
            status_help.contains(&flag),
            "{COMPOSE}: healthcheck: {flag} is not an option of `gait status --help`"
        );
    }

    // The images copy configs/*.toml to /etc/gait-rl/configs/.
    for (place, args) in learner_commands
        .iter()
        .filter(|(place, _)| !place.starts_with(K8S_BASE))
    {
        let config = args[0]
            .strip_prefix("/etc/gait-rl/configs/")
            .unwrap_or_else(|| {
                panic!(
                    "{place}: the config '{}' is not in /etc/gait-rl/configs/",
                    args[0]
                )
            });
        assert!(
            common::repo_root().join("configs").join(config).is_file(),
            "{place}: configs/{config} does not exist"
        );
    }
}

#[test]
#[allow(
    clippy::too_many_lines,
    reason = "one port followed through every manifest that names it"
)]
fn ports_agree_from_listen_address_to_clients() {
    let compose_command = compose_learner_command();
    let grpc = address_port(&flag_value(&compose_command, "--listen", COMPOSE), COMPOSE);
    let metrics = address_port(
        &flag_value(&compose_command, "--metrics-listen", COMPOSE),
        COMPOSE,
    );
    let mut commands = vec![(
        format!("{K8S_BASE}: Deployment {LEARNER} args"),
        k8s_learner_args(),
    )];
    commands.extend(learner_cmds().map(|(file, cmd)| (format!("{file}: CMD"), cmd)));
    for (place, args) in &commands {
        assert_eq!(
            address_port(&flag_value(args, "--listen", place), place),
            grpc,
            "{place}: --listen port differs from {COMPOSE}"
        );
        assert_eq!(
            address_port(&flag_value(args, "--metrics-listen", place), place),
            metrics,
            "{place}: --metrics-listen port differs from {COMPOSE}"
        );
    }
    for (place, text) in [
        (DOCKERFILE_LEARNER, read(DOCKERFILE_LEARNER)),
        (BUILD_IMAGES, read(BUILD_IMAGES)),
    ] {
        assert_eq!(
            exposed_ports(&text, place),
            BTreeSet::from([grpc, metrics]),
            "{place}: EXPOSE must be the gRPC and metrics ports"
        );
    }

    // compose: published container ports, healthcheck, the actors' learner URL.
    let published: BTreeSet<u16> = service("learner")
        .at("ports")
        .items()
        .iter()
        .map(|p| address_port(&substitute_defaults(&p.str()), &p.place()))
        .collect();
    assert_eq!(
        published,
        BTreeSet::from([grpc, metrics]),
        "{COMPOSE}: services.learner.ports: container ports must be the --listen ports"
    );
    let healthcheck = service("learner").path("healthcheck.test").strings();
    let (_, health_port) = url_host_port(&flag_value(&healthcheck, "--learner", COMPOSE), COMPOSE);
    assert_eq!(
        health_port, grpc,
        "{COMPOSE}: services.learner.healthcheck --learner port"
    );
    let compose_url = service("actor").path("environment.GAIT_LEARNER");
    let (host, port) = url_host_port(&compose_url.str(), &compose_url.place());
    assert!(
        compose().at("services").keys().contains(&host),
        "{}: host '{host}' is not a compose service",
        compose_url.place()
    );
    assert_eq!(
        host,
        "learner",
        "{}: host must be the learner's service",
        compose_url.place()
    );
    assert_eq!(port, grpc, "{}: port", compose_url.place());

    // Kubernetes: containerPorts, probes, Service, annotation, the actors' learner URL.
    let learner = container(LEARNER);
    assert_eq!(
        container_port(&learner, "grpc"),
        grpc,
        "{}: containerPort grpc",
        learner.place()
    );
    assert_eq!(
        container_port(&learner, "metrics"),
        metrics,
        "{}: containerPort metrics",
        learner.place()
    );
    for probe in ["readinessProbe", "livenessProbe"] {
        let port = learner.path(&format!("{probe}.grpc.port"));
        assert_eq!(port.port(), grpc, "{}: the gRPC probe's port", port.place());
    }
    let svc = k8s_object("Service", LEARNER);
    for (name, port) in [("grpc", grpc), ("metrics", metrics)] {
        let entry = svc.path("spec.ports").named(name);
        assert_eq!(entry.at("port").port(), port, "{}.port", entry.place());
        let target = entry.at("targetPort").text();
        assert!(
            target == name || target == port.to_string(),
            "{}.targetPort: '{target}' is neither the container port '{name}' nor {port}",
            entry.place()
        );
    }
    let annotation = svc.path("metadata.annotations").at("prometheus.io/port");
    assert_eq!(
        annotation.port(),
        metrics,
        "{}: must be the metrics port",
        annotation.place()
    );
    let scrape = svc.path("metadata.annotations").at("prometheus.io/scrape");
    assert_eq!(scrape.text(), "true", "{}", scrape.place());
    let selector = svc.path("spec.selector");
    let pod_labels = k8s_object("Deployment", LEARNER).path("spec.template.metadata.labels");
    for key in selector.keys() {
        assert_eq!(
            pod_labels.get(&key).map(|l| l.text()),
            Some(selector.at(&key).text()),
            "{}.{key}: the learner's pods lack this label",
            selector.place()
        );
    }
    let k8s_url = env_value(&container(ACTOR), "GAIT_LEARNER");
    let place = format!("{K8S_BASE}: Deployment {ACTOR} env GAIT_LEARNER");
    let (host, port) = url_host_port(&k8s_url, &place);
    assert_eq!(host, LEARNER, "{place}: host must be the Service's name");
    assert_eq!(port, grpc, "{place}: port must be the Service's grpc port");
}

#[test]
#[allow(
    clippy::too_many_lines,
    reason = "one mount followed through compose and each Kubernetes object"
)]
fn experiment_config_and_run_directory_are_mounted() {
    let copy = format!("{K8S_BASE}/walk_torque_ppo.toml");
    let bytes = |rel: &str| {
        std::fs::read(common::repo_root().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
    };
    assert!(
        bytes(&copy) == bytes("configs/walk_torque_ppo.toml"),
        "{copy} must be an exact copy of configs/walk_torque_ppo.toml (cp it again)"
    );

    let kustomization = kustomization();
    let listed: Vec<String> = kustomization.at("resources").strings();
    for file in &listed {
        assert!(
            common::repo_root().join(K8S_BASE).join(file).is_file(),
            "{}: resources lists {file}, which does not exist",
            kustomization.place()
        );
    }
    for entry in std::fs::read_dir(common::repo_root().join(K8S_BASE)).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        if name.ends_with(".yaml") && name != "kustomization.yaml" {
            assert!(
                listed.contains(&name),
                "{}: resources does not list {name}",
                kustomization.place()
            );
        }
    }

    let generator = kustomization
        .at("configMapGenerator")
        .named("gait-rl-experiment");
    let files = generator.at("files").strings();
    // A files entry is `path` or `key=path`; the key (the file name in the volume) is the first.
    let keys: Vec<&str> = files.iter().map(|f| f.split('=').next().unwrap()).collect();
    let paths: Vec<&str> = files
        .iter()
        .map(|f| f.rsplit('=').next().unwrap())
        .collect();
    assert!(
        paths.contains(&"walk_torque_ppo.toml"),
        "{}.files must list walk_torque_ppo.toml",
        generator.place()
    );

    let deployment = k8s_object("Deployment", LEARNER);
    let volumes = deployment.path("spec.template.spec.volumes");
    let learner = container(LEARNER);
    let args = k8s_learner_args();
    let experiment = volumes
        .items()
        .into_iter()
        .find(|v| v.get("configMap").is_some())
        .unwrap_or_else(|| panic!("{}: no configMap volume", volumes.place()));
    assert_eq!(
        experiment.path("configMap.name").str(),
        "gait-rl-experiment",
        "{}: configMap.name must be the generator's name",
        experiment.place()
    );
    let config_dir = mount_path(&learner, &experiment.at("name").str());
    assert_eq!(
        args[0],
        format!("{config_dir}/walk_torque_ppo.toml"),
        "{}: args[0] must be the ConfigMap's mountPath + /walk_torque_ppo.toml",
        learner.place()
    );
    assert!(
        keys.contains(&"walk_torque_ppo.toml"),
        "{}: the ConfigMap must hold walk_torque_ppo.toml",
        generator.place()
    );

    let runs = volumes
        .items()
        .into_iter()
        .find(|v| v.get("persistentVolumeClaim").is_some())
        .unwrap_or_else(|| panic!("{}: no persistentVolumeClaim volume", volumes.place()));
    let claim = runs.path("persistentVolumeClaim.claimName").str();
    k8s_object("PersistentVolumeClaim", &claim);
    let runs_dir = mount_path(&learner, &runs.at("name").str());
    let run_dir = flag_value(&args, "--run-dir", &learner.place());
    assert!(
        Path::new(&run_dir).starts_with(&runs_dir),
        "{}: --run-dir {run_dir} is not on the volume {claim} mounted at {runs_dir}",
        learner.place()
    );

    // compose: the run directory lies on the `runs` volume too.
    let mount = service("learner")
        .at("volumes")
        .strings()
        .into_iter()
        .find(|v| v.starts_with("runs:"))
        .unwrap_or_else(|| panic!("{COMPOSE}: services.learner.volumes has no runs:"));
    let compose_runs = mount.split(':').nth(1).unwrap();
    let compose_run_dir = flag_value(&compose_learner_command(), "--run-dir", COMPOSE);
    assert!(
        Path::new(&compose_run_dir).starts_with(compose_runs),
        "{COMPOSE}: --run-dir {compose_run_dir} is not on the runs volume ({compose_runs})"
    );
}

#[test]
#[allow(
    clippy::too_many_lines,
    reason = "a checklist of the Kubernetes objects, one assertion group each"
)]
fn secret_probe_service_strategy_and_overlay_are_consistent() {
    // The token Secret is generated from a file outside git, never a placeholder among the
    // resources that `kubectl apply -k` would set back.
    assert!(
        k8s_objects().iter().all(|o| o.at("kind").str() != "Secret"),
        "{K8S_BASE}: a Secret among the resources would be re-applied by `kubectl apply -k`"
    );
    let generators = kustomization().at("secretGenerator");
    for deployment in [LEARNER, ACTOR] {
        let env = container(deployment).at("env");
        let refs: Vec<Node> = env
            .items()
            .iter()
            .filter_map(|e| e.get("valueFrom").and_then(|v| v.get("secretKeyRef")))
            .collect();
        assert!(
            !refs.is_empty(),
            "{}: no secretKeyRef (GAIT_TOKEN)",
            env.place()
        );
        for reference in refs {
            let (name, key) = (reference.at("name").str(), reference.at("key").str());
            let generator = generators.named(&name);
            let files = generator.at("files").strings();
            let file = files
                .iter()
                .find(|f| generated_key(f) == key)
                .unwrap_or_else(|| {
                    panic!(
                        "{}: Secret '{name}' of {} has no key '{key}'",
                        reference.place(),
                        generator.place()
                    )
                });
            let path = format!("{K8S_BASE}/{}", file.rsplit('=').next().unwrap());
            assert!(
                gitignored(&path),
                "{}: {path} holds a secret: .gitignore must list /{path}",
                generator.place()
            );
        }
    }

    let proto = read("proto/gait.proto");
    let package = proto
        .lines()
        .find_map(|l| l.trim().strip_prefix("package "))
        .and_then(|p| p.strip_suffix(';'))
        .expect("proto/gait.proto: package");
    assert!(
        proto.lines().any(|l| l.trim() == "service Learner {"),
        "proto/gait.proto: no `service Learner`"
    );
    let learner = container(LEARNER);
    for probe in ["readinessProbe", "livenessProbe"] {
        let service = learner.path(&format!("{probe}.grpc.service"));
        assert_eq!(
            service.str(),
            format!("{package}.Learner"),
            "{}: must be the package and service of proto/gait.proto",
            service.place()
        );
    }

    let deployment = k8s_object("Deployment", LEARNER);
    assert_eq!(
        deployment.path("spec.strategy.type").str(),
        "Recreate",
        "{}: spec.strategy.type: two learners must never share a run directory",
        deployment.place()
    );
    assert_eq!(
        deployment.path("spec.replicas").text(),
        "1",
        "{}: spec.replicas",
        deployment.place()
    );

    let overlay = yaml_file(OVERLAY);
    assert_eq!(
        overlay.at("resources").strings(),
        ["../../base"],
        "{}: resources must be the base",
        overlay.place()
    );
    let deployments: Vec<String> = k8s_objects()
        .iter()
        .filter(|o| o.at("kind").str() == "Deployment")
        .map(|o| o.path("metadata.name").str())
        .collect();
    for entry in overlay.at("replicas").items() {
        let name = entry.at("name").str();
        assert!(
            deployments.contains(&name),
            "{}.name: '{name}' is not a Deployment of the base",
            entry.place()
        );
        entry
            .at("count")
            .text()
            .parse::<u32>()
            .unwrap_or_else(|_| panic!("{}.count is not a number", entry.place()));
    }
}

/// The key of a generator's `files` entry: `key=path`, or the path's file name.
fn generated_key(entry: &str) -> &str {
    match entry.split_once('=') {
        Some((key, _)) => key,
        None => entry.rsplit('/').next().unwrap(),
    }
}

/// Whether `.gitignore` lists `rel` (or a directory above it) anchored at the root.
fn gitignored(rel: &str) -> bool {
    read(".gitignore").lines().any(|line| {
        let line = line.trim().trim_end_matches('/');
        line.strip_prefix('/')
            .is_some_and(|entry| rel == entry || rel.starts_with(&format!("{entry}/")))
    })
}

const COMPOSE_TLS: &str = "deploy/docker-compose.tls.yml";
const K8S_TLS: &str = "deploy/k8s/overlays/tls";
/// The files `deploy/make-certs.sh` writes (the keys stay private).
const CERT_FILES: [&str; 6] = [
    "ca.crt",
    "ca.key",
    "server.crt",
    "server.key",
    "client.crt",
    "client.key",
];

#[test]
fn compose_publishes_on_loopback_and_generates_a_token_when_none_is_set() {
    for port in service("learner").at("ports").items() {
        let text = port.str();
        assert!(
            text.starts_with("${GAIT_BIND:-127.0.0.1}:"),
            "{}: '{text}' must publish on ${{GAIT_BIND:-127.0.0.1}} (this machine unless told)",
            port.place()
        );
    }
    // No default token anywhere: GAIT_TOKEN is empty unless set, then the token file counts.
    let token = service("token");
    let command = token.at("command").strings();
    assert_eq!(
        token.at("entrypoint").strings(),
        ["/usr/local/bin/gait"],
        "{}: the token service runs the gait CLI of the learner image",
        token.place()
    );
    assert_eq!(command[0], "token", "{}: `gait token FILE`", token.place());
    help("gait", &["token"]);
    let file = &command[1];
    let mounted = |service_name: &str| {
        service(service_name)
            .at("volumes")
            .strings()
            .iter()
            .filter_map(|v| v.split(':').nth(1).map(String::from))
            .any(|target| Path::new(file).starts_with(target))
    };
    assert!(
        mounted("token"),
        "{COMPOSE}: the token service's volume holds {file}"
    );
    for name in ["learner", "actor"] {
        let environment = service(name).at("environment");
        assert_eq!(
            environment.at("GAIT_TOKEN").str(),
            "${GAIT_TOKEN:-}",
            "{}: GAIT_TOKEN has no default token",
            environment.place()
        );
        assert_eq!(
            &environment.at("GAIT_TOKEN_FILE").str(),
            file,
            "{}: GAIT_TOKEN_FILE must be the file the token service writes",
            environment.place()
        );
        assert!(
            mounted(name),
            "{COMPOSE}: services.{name} must mount {file}"
        );
        let after = service(name).path("depends_on.token.condition");
        assert_eq!(
            after.str(),
            "service_completed_successfully",
            "{}",
            after.place()
        );
    }
    assert!(help_has_env(&help(ACTOR, &[]), "GAIT_TOKEN_FILE"));
}

#[test]
fn the_tls_switch_of_compose_covers_learner_actors_and_health_check() {
    let learner_help = help(LEARNER, &[]);
    let actor_help = help(ACTOR, &[]);
    let status_help = help("gait", &["status"]);
    let script = read("deploy/make-certs.sh");
    for file in CERT_FILES {
        assert!(
            script.contains(file.split('.').next().unwrap()),
            "make-certs.sh: {file}"
        );
    }

    // compose: the overlay mounts the certificates, every GAIT_* variable exists, the URLs
    // are https and the health check speaks TLS.
    let overlay = yaml_file(COMPOSE_TLS);
    let grpc = address_port(
        &flag_value(&compose_learner_command(), "--listen", COMPOSE),
        COMPOSE,
    );
    for (name, help_text) in [("learner", &learner_help), ("actor", &actor_help)] {
        let service = overlay.path("services").at(name);
        let mount = service
            .at("volumes")
            .strings()
            .into_iter()
            .find(|v| v.starts_with("${GAIT_CERTS:-./certs}:"))
            .unwrap_or_else(|| {
                panic!("{COMPOSE_TLS}: {name} does not mount ${{GAIT_CERTS:-./certs}}")
            });
        let target = mount.split(':').nth(2).unwrap().to_string();
        let environment = service.at("environment");
        for key in environment.keys() {
            let value = environment.at(&key).str();
            let known = help_has_env(help_text, &key)
                || (name == "learner" && help_has_env(&status_help, &key))
                || key == "GAIT_LEARNER";
            assert!(known, "{}: {key} is read by no binary", environment.place());
            if let Some(file) = value.strip_prefix(&format!("{target}/")) {
                assert!(
                    CERT_FILES.contains(&file),
                    "{}: {key}: no such file",
                    environment.place()
                );
            }
        }
    }
    let actor_url = overlay
        .path("services.actor.environment.GAIT_LEARNER")
        .str();
    assert_eq!(
        actor_url,
        format!("https://learner:{grpc}"),
        "{COMPOSE_TLS}: the actors' URL"
    );
    let check = overlay.path("services.learner.healthcheck.test").strings();
    let url = flag_value(&check, "--learner", COMPOSE_TLS);
    assert_eq!(
        url,
        format!("https://localhost:{grpc}"),
        "{COMPOSE_TLS}: the health check"
    );
    assert!(check.contains(&"--health".to_string()));
    assert!(
        gitignored("deploy/certs"),
        ".gitignore must list /deploy/certs/ (make-certs.sh's default)"
    );
}

#[test]
fn the_tls_overlay_of_kubernetes_covers_learner_actors_and_probes() {
    let learner_help = help(LEARNER, &[]);
    let actor_help = help(ACTOR, &[]);
    let status_help = help("gait", &["status"]);
    let grpc = address_port(
        &flag_value(&compose_learner_command(), "--listen", COMPOSE),
        COMPOSE,
    );
    // Kubernetes: the overlay's Secrets come from make-certs.sh's files outside git, its
    // patches exist, and the probes run gait status over TLS on the gRPC port.
    let kustomization = yaml_file(&format!("{K8S_TLS}/kustomization.yaml"));
    assert_eq!(kustomization.at("resources").strings(), ["../../base"]);
    for generator in kustomization.at("secretGenerator").items() {
        for file in generator.at("files").strings() {
            assert!(
                CERT_FILES.contains(&generated_key(&file)),
                "{}: {file} is not made by make-certs.sh",
                generator.place()
            );
            assert!(
                gitignored(&format!("{K8S_TLS}/{file}")),
                "{K8S_TLS}/{file} is not gitignored"
            );
        }
    }
    for patch in kustomization.at("patches").items() {
        let path = patch.at("path").str();
        assert!(
            common::repo_root().join(K8S_TLS).join(&path).is_file(),
            "{}: {path} does not exist",
            patch.place()
        );
    }
    let probes = yaml_file(&format!("{K8S_TLS}/learner-probes.yaml"));
    for operation in probes.items() {
        let command = operation.path("value.exec.command").strings();
        assert_eq!(
            command[..2],
            ["/usr/local/bin/gait", "status"],
            "{}",
            operation.place()
        );
        let url = flag_value(&command, "--learner", &operation.place());
        assert_eq!(
            url,
            format!("https://localhost:{grpc}"),
            "{}",
            operation.place()
        );
    }
    let actor = yaml_file(&format!("{K8S_TLS}/actor.yaml"));
    let env = actor.path("spec.template.spec.containers").items()[0].at("env");
    assert_eq!(
        env.named("GAIT_LEARNER").at("value").str(),
        format!("https://{LEARNER}:{grpc}"),
        "{}",
        env.place()
    );
    for file in [
        format!("{K8S_TLS}/learner.yaml"),
        format!("{K8S_TLS}/actor.yaml"),
    ] {
        let help_text = if file.ends_with("learner.yaml") {
            &learner_help
        } else {
            &actor_help
        };
        let container = yaml_file(&file)
            .path("spec.template.spec.containers")
            .items()[0]
            .clone();
        for entry in container.at("env").items() {
            let key = entry.at("name").str();
            let known = help_has_env(help_text, &key)
                || help_has_env(&status_help, &key)
                || key == "GAIT_LEARNER";
            assert!(known, "{}: {key} is read by no binary", entry.place());
        }
    }
}
