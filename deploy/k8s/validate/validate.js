#!/usr/bin/env node
// Offline check of the Kustomize base deploy/k8s: no cluster, no kubectl.
//
//   node validate.js [--base DIR] [--server-config FILE]
//
// DIR (default: the folder above this one) is rendered here: its
// kustomization.yaml may hold apiVersion, kind and `resources:` naming plain
// YAML files in DIR; anything else is refused, never ignored. For every
// object of those files:
//   1. the kubernetes-models class of its apiVersion/kind validates it (an
//      apiVersion/kind it has no class for fails);
//   2. every key must be in that class's schema. The schemas allow unknown
//      keys, so the object is run through the class's compiled validator
//      behind a Proxy that records which keys the validator reads at each
//      path and where it enumerates a map (labels, data, limits); a key it
//      never read is not in the schema (a `readinesProbe` typo fails);
//   3. project rules (probes, resources, security, references between the
//      objects, the server's configuration keys against FILE, default:
//      deploy/config/cairn-server.yaml).
// Prints one line per object and a summary; exits 0 only if all pass, 1 on
// any failure, 2 when it cannot run (bad arguments, missing node_modules).
'use strict';

const fs = require('fs');
const path = require('path');

let YAML;
try {
  YAML = require('yaml');
  require.resolve('kubernetes-models/package.json');
} catch (e) {
  console.error(`validate: ${e.message}\nvalidate: run \`npm ci --prefix ${__dirname}\` first`);
  process.exit(2);
}

const NAME_LABEL = 'app.kubernetes.io/name';
const APP = 'cairn-server';
const STARTUP_BUDGET_S = 600; // the index build of a large map (deployment.yaml)

function parseArgs(argv) {
  const args = {
    base: path.resolve(__dirname, '..'),
    serverConfig: path.resolve(__dirname, '..', '..', 'config', 'cairn-server.yaml'),
  };
  for (let i = 0; i < argv.length; i++) {
    const a = argv[i];
    const value = () => {
      if (i + 1 >= argv.length) usage(`${a} needs a value`);
      return argv[++i];
    };
    if (a === '--base') args.base = path.resolve(value());
    else if (a === '--server-config') args.serverConfig = path.resolve(value());
    else if (a === '-h' || a === '--help') usage(null);
    else usage(`unknown argument '${a}'`);
  }
  return args;
}

function usage(err) {
  const text = 'usage: node validate.js [--base DIR] [--server-config FILE]';
  if (err) {
    console.error(`validate: ${err}\n${text}`);
    process.exit(2);
  }
  console.log(text);
  process.exit(0);
}

// ---------------------------------------------------------------- rendering

const KUSTOMIZATION_KEYS = new Set(['apiVersion', 'kind', 'resources']);

// YAML as Kubernetes reads it (sigs.k8s.io/yaml: YAML 1.1, so `yes` is a
// boolean); duplicate keys and any parse warning are errors.
function parseYamlDocs(text, file) {
  const docs = YAML.parseAllDocuments(text, { version: '1.1', uniqueKeys: true, prettyErrors: true });
  const out = [];
  docs.forEach((doc, i) => {
    const problems = [...doc.errors, ...doc.warnings];
    if (problems.length) throw new Error(`${file}: document ${i + 1}: ${problems.map((p) => p.message).join('; ')}`);
    const value = doc.toJS({ maxAliasCount: 0 });
    if (value === null || value === undefined) return; // an empty document (a trailing ---)
    out.push({ value, index: i + 1 });
  });
  return out;
}

function isPlainObject(v) {
  return v !== null && typeof v === 'object' && !Array.isArray(v);
}

// Returns { objects: [{obj, file, doc}], problems: [string] }.
function renderBase(base) {
  const problems = [];
  const objects = [];
  for (const other of ['kustomization.yml', 'Kustomization']) {
    if (fs.existsSync(path.join(base, other))) problems.push(`${other}: only kustomization.yaml is understood`);
  }
  const kfile = path.join(base, 'kustomization.yaml');
  let k;
  try {
    const docs = parseYamlDocs(fs.readFileSync(kfile, 'utf8'), 'kustomization.yaml');
    if (docs.length !== 1 || !isPlainObject(docs[0].value)) throw new Error('kustomization.yaml: expected one mapping');
    k = docs[0].value;
  } catch (e) {
    problems.push(e.message);
    return { objects, problems };
  }
  for (const key of Object.keys(k)) {
    if (!KUSTOMIZATION_KEYS.has(key)) problems.push(`kustomization.yaml: '${key}' is not supported by this renderer (only resources:)`);
  }
  if (k.apiVersion !== 'kustomize.config.k8s.io/v1beta1') problems.push(`kustomization.yaml: apiVersion '${k.apiVersion}', expected kustomize.config.k8s.io/v1beta1`);
  if (k.kind !== 'Kustomization') problems.push(`kustomization.yaml: kind '${k.kind}', expected Kustomization`);
  if (!Array.isArray(k.resources) || k.resources.length === 0) {
    problems.push('kustomization.yaml: resources must be a non-empty list of files');
    return { objects, problems };
  }
  const listed = new Set();
  for (const r of k.resources) {
    if (typeof r !== 'string' || r === '') {
      problems.push(`kustomization.yaml: resource ${JSON.stringify(r)} is not a file name`);
      continue;
    }
    if (/^[a-z][a-z0-9+.-]*:/i.test(r) || r.includes('?') || path.isAbsolute(r)) {
      problems.push(`kustomization.yaml: resource '${r}': only relative paths of local files are supported`);
      continue;
    }
    const full = path.resolve(base, r);
    if (path.relative(base, full).startsWith('..')) {
      problems.push(`kustomization.yaml: resource '${r}' is outside the base`);
      continue;
    }
    if (listed.has(full)) {
      problems.push(`kustomization.yaml: resource '${r}' is listed twice`);
      continue;
    }
    listed.add(full);
    let stat;
    try {
      stat = fs.statSync(full);
    } catch (e) {
      problems.push(`kustomization.yaml: resource '${r}' does not exist`);
      continue;
    }
    if (!stat.isFile()) {
      problems.push(`kustomization.yaml: resource '${r}' is not a file (directories and bases are not supported)`);
      continue;
    }
    if (!/\.ya?ml$/.test(r)) {
      problems.push(`kustomization.yaml: resource '${r}' is not a .yaml file`);
      continue;
    }
    try {
      for (const d of parseYamlDocs(fs.readFileSync(full, 'utf8'), r)) {
        if (!isPlainObject(d.value)) problems.push(`${r}: document ${d.index} is not a mapping`);
        else objects.push({ obj: d.value, file: r, doc: d.index });
      }
    } catch (e) {
      problems.push(e.message);
    }
  }
  // A manifest in the base that the kustomization does not list is never applied.
  for (const f of fs.readdirSync(base)) {
    if (/\.ya?ml$/.test(f) && f !== 'kustomization.yaml' && !listed.has(path.resolve(base, f))) {
      problems.push(`${f}: in ${base} but not listed in kustomization.yaml resources`);
    }
  }
  const ids = new Map();
  for (const o of objects) {
    const id = `${o.obj.apiVersion}/${o.obj.kind}/${o.obj.metadata && o.obj.metadata.name}`;
    if (ids.has(id)) problems.push(`${o.file}: ${o.obj.kind}/${o.obj.metadata.name} is also in ${ids.get(id)}`);
    else ids.set(id, o.file);
  }
  return { objects, problems };
}

// ---------------------------------------------------- kubernetes-models checks

// The kubernetes-models class for apiVersion/kind, or null. Classes live at
// kubernetes-models/<group>/<version>/<Kind> (core: v1/<Kind>).
function modelClass(apiVersion, kind) {
  if (typeof apiVersion !== 'string' || typeof kind !== 'string') return null;
  const m = /^(?:([a-z0-9]([a-z0-9.-]*[a-z0-9])?)\/)?(v[0-9]+(?:(?:alpha|beta)[0-9]+)?)$/.exec(apiVersion);
  if (!m || !/^[A-Z][A-Za-z0-9]*$/.test(kind)) return null;
  const group = m[1];
  const version = m[3];
  const mod = group ? `kubernetes-models/${group}/${version}/${kind}` : `kubernetes-models/${version}/${kind}`;
  let exported;
  try {
    exported = require(mod);
  } catch (e) {
    if (e.code === 'MODULE_NOT_FOUND' || e.code === 'ERR_PACKAGE_PATH_NOT_EXPORTED') return null;
    throw e;
  }
  const Cls = exported && exported[kind];
  if (typeof Cls !== 'function' || Cls.apiVersion !== apiVersion || Cls.kind !== kind) return null;
  return Cls;
}

function schemaErrors(Cls, obj) {
  try {
    new Cls(obj).validate();
    return [];
  } catch (e) {
    if (Array.isArray(e.errors) && e.errors.length) {
      return e.errors.map((x) => `schema: ${x.instancePath || '/'} ${x.message}${x.params && x.params.allowedValues ? ` (${x.params.allowedValues.join(', ')})` : ''}`);
    }
    return [`schema: ${e.message}`];
  }
}

function pointer(parent, key) {
  return `${parent}/${String(key).replace(/~/g, '~0').replace(/\//g, '~1')}`;
}

// Keys of `obj` that the class's compiled schema validator never reads:
// keys the schema does not define. Paths where the validator enumerates the
// object (maps: labels, data, resource lists) accept every key.
function unknownKeys(Cls, obj) {
  const read = new Map(); // path -> Set of keys the validator looked up
  const maps = new Set(); // paths the validator enumerated
  const proxies = new Map();
  const note = (p, key) => {
    if (typeof key !== 'string') return;
    if (!read.has(p)) read.set(p, new Set());
    read.get(p).add(key);
  };
  const wrap = (value, p) => {
    if (value === null || typeof value !== 'object') return value;
    if (proxies.has(p)) return proxies.get(p);
    const proxy = new Proxy(value, {
      get(target, key, receiver) {
        const v = Reflect.get(target, key, receiver);
        if (typeof key === 'string' && Object.prototype.hasOwnProperty.call(target, key)) {
          note(p, key);
          return wrap(v, pointer(p, key));
        }
        note(p, key);
        return v;
      },
      has(target, key) {
        note(p, key);
        return Reflect.has(target, key);
      },
      ownKeys(target) {
        maps.add(p);
        return Reflect.ownKeys(target);
      },
    });
    proxies.set(p, proxy);
    return proxy;
  };
  try {
    Cls.prototype.validate.call(wrap(obj, ''));
  } catch (e) {
    // type errors are reported by schemaErrors; unknown keys are still collected
  }
  if (!read.has('') || !read.get('').has('apiVersion')) {
    throw new Error(`the ${Cls.kind} validator read no keys: the unknown-key check cannot work with this kubernetes-models`);
  }
  const out = [];
  const walk = (v, p) => {
    if (Array.isArray(v)) {
      v.forEach((x, i) => walk(x, pointer(p, i)));
      return;
    }
    if (!isPlainObject(v)) return;
    const known = read.get(p) || new Set();
    for (const key of Object.keys(v)) {
      if (maps.has(p) || known.has(key)) walk(v[key], pointer(p, key));
      else out.push(`unknown key ${pointer(p, key)} (not in the ${Cls.apiVersion} ${Cls.kind} schema)`);
    }
  };
  walk(obj, '');
  return out;
}

// ---------------------------------------------------------- project checks

// A Kubernetes quantity as a number (cores, bytes), or NaN.
function quantity(q) {
  if (typeof q === 'number') return q;
  if (typeof q !== 'string') return NaN;
  const m = /^([0-9]+(?:\.[0-9]+)?)(m|k|M|G|T|P|E|Ki|Mi|Gi|Ti|Pi|Ei)?$/.exec(q);
  if (!m) return NaN;
  const scale = { m: 1e-3, k: 1e3, M: 1e6, G: 1e9, T: 1e12, P: 1e15, E: 1e18, Ki: 2 ** 10, Mi: 2 ** 20, Gi: 2 ** 30, Ti: 2 ** 40, Pi: 2 ** 50, Ei: 2 ** 60 };
  return parseFloat(m[1]) * (m[2] ? scale[m[2]] : 1);
}

function labelsMatch(selector, labels) {
  if (!isPlainObject(selector) || Object.keys(selector).length === 0) return false;
  return Object.entries(selector).every(([k, v]) => labels && labels[k] === v);
}

// matchLabels of a LabelSelector; matchExpressions are not evaluated here.
function selectorLabels(sel, errs, what) {
  if (!isPlainObject(sel)) {
    errs.push(`${what}: no selector`);
    return null;
  }
  if (sel.matchExpressions) errs.push(`${what}: matchExpressions are not supported by this validator`);
  return sel.matchLabels || null;
}

function reference(path_) {
  return YAML.parse(fs.readFileSync(path_, 'utf8'));
}

// The server's configuration in a ConfigMap value: a flat mapping whose keys
// all appear in the reference file (the server refuses unknown keys).
function serverConfigErrors(text, refKeys, where) {
  let cfg;
  try {
    cfg = YAML.parse(text, { uniqueKeys: true });
  } catch (e) {
    return [`${where}: not YAML: ${e.message}`];
  }
  if (cfg === null || cfg === undefined) return [];
  if (!isPlainObject(cfg)) return [`${where}: the top level must be a mapping of key: value`];
  const errs = [];
  for (const [key, value] of Object.entries(cfg)) {
    if (!refKeys.has(key)) errs.push(`${where}: unknown key '${key}' (the server refuses keys not in deploy/config/cairn-server.yaml)`);
    else if (value !== null && typeof value === 'object') errs.push(`${where}: key '${key}' must have a single value`);
  }
  return errs;
}

function containerSecurityErrors(pod, c, where) {
  const errs = [];
  const psc = pod.securityContext || {};
  const csc = c.securityContext || {};
  const eff = (k) => (csc[k] !== undefined ? csc[k] : psc[k]);
  if (eff('runAsNonRoot') !== true) errs.push(`${where}: runAsNonRoot must be true`);
  const uid = eff('runAsUser');
  if (!Number.isInteger(uid) || uid === 0) errs.push(`${where}: runAsUser must be a non-zero uid`);
  if (csc.readOnlyRootFilesystem !== true) errs.push(`${where}: readOnlyRootFilesystem must be true`);
  if (csc.allowPrivilegeEscalation !== false) errs.push(`${where}: allowPrivilegeEscalation must be false`);
  const drop = (csc.capabilities && csc.capabilities.drop) || [];
  if (!drop.includes('ALL')) errs.push(`${where}: capabilities.drop must include ALL`);
  if (csc.capabilities && csc.capabilities.add && csc.capabilities.add.length) errs.push(`${where}: adds capabilities`);
  const seccomp = (csc.seccompProfile || psc.seccompProfile || {}).type;
  if (seccomp !== 'RuntimeDefault' && seccomp !== 'Localhost') errs.push(`${where}: seccompProfile must be RuntimeDefault`);
  if (csc.privileged) errs.push(`${where}: privileged`);
  return errs;
}

const PROBE_HANDLERS = ['exec', 'httpGet', 'tcpSocket', 'grpc'];

function deploymentErrors(d, all) {
  const errs = [];
  const spec = d.spec || {};
  const tmpl = spec.template || {};
  const podLabels = (tmpl.metadata && tmpl.metadata.labels) || {};
  const pod = tmpl.spec || {};
  const sel = selectorLabels(spec.selector, errs, 'spec.selector');
  if (sel && !labelsMatch(sel, podLabels)) errs.push('spec.selector does not match the pod template labels');
  if (podLabels[NAME_LABEL] !== APP) errs.push(`pod template lacks the label ${NAME_LABEL}: ${APP}`);
  const configMaps = new Map(all.filter((o) => o.obj.kind === 'ConfigMap').map((o) => [o.obj.metadata.name, o.obj]));
  const secrets = new Map(all.filter((o) => o.obj.kind === 'Secret').map((o) => [o.obj.metadata.name, o.obj]));
  const volumes = new Map((pod.volumes || []).map((v) => [v.name, v]));
  const secretHas = (name, key, where) => {
    const s = secrets.get(name);
    if (!s) errs.push(`${where}: Secret '${name}' is not in the base`);
    else if (key !== undefined && !((s.data && key in s.data) || (s.stringData && key in s.stringData))) errs.push(`${where}: Secret '${name}' has no key '${key}'`);
  };
  for (const v of pod.volumes || []) {
    if (v.configMap) {
      const cm = configMaps.get(v.configMap.name);
      if (!cm) errs.push(`volume ${v.name}: ConfigMap '${v.configMap.name}' is not in the base`);
      else for (const it of v.configMap.items || []) if (!(cm.data && it.key in cm.data)) errs.push(`volume ${v.name}: ConfigMap '${cm.metadata.name}' has no key '${it.key}'`);
    }
    if (v.secret) secretHas(v.secret.secretName, undefined, `volume ${v.name}`);
  }
  const grace = pod.terminationGracePeriodSeconds === undefined ? 30 : pod.terminationGracePeriodSeconds;
  const containers = pod.containers || [];
  if (!containers.length) errs.push('no containers');
  for (const c of containers) {
    const w = `container ${c.name}`;
    const ports = c.ports || [];
    for (const kind of ['readinessProbe', 'livenessProbe', 'startupProbe']) {
      const p = c[kind];
      if (!p) {
        errs.push(`${w}: no ${kind}`);
        continue;
      }
      const handlers = PROBE_HANDLERS.filter((h) => p[h] !== undefined);
      if (handlers.length !== 1 || handlers[0] !== 'grpc') errs.push(`${w}: ${kind} must use grpc only (has ${handlers.join(', ') || 'no handler'})`);
      else if (!ports.some((x) => x.containerPort === p.grpc.port)) errs.push(`${w}: ${kind} grpc port ${p.grpc.port} is not a container port`);
    }
    if (c.startupProbe) {
      const budget = (c.startupProbe.failureThreshold || 3) * (c.startupProbe.periodSeconds || 10);
      if (budget < STARTUP_BUDGET_S) errs.push(`${w}: startupProbe allows ${budget} s, the index build of a large map needs up to ${STARTUP_BUDGET_S} s`);
    }
    const res = c.resources || {};
    for (const part of ['requests', 'limits']) {
      for (const r of ['cpu', 'memory']) {
        const q = res[part] && res[part][r];
        if (q === undefined) errs.push(`${w}: resources.${part}.${r} not set`);
        else if (!(quantity(q) > 0)) errs.push(`${w}: resources.${part}.${r} '${q}' is not a positive quantity`);
      }
    }
    for (const r of ['cpu', 'memory']) {
      const lo = quantity(res.requests && res.requests[r]);
      const hi = quantity(res.limits && res.limits[r]);
      if (lo > hi) errs.push(`${w}: resources.requests.${r} is above the limit`);
    }
    errs.push(...containerSecurityErrors(pod, c, w));
    for (const e of c.env || []) {
      const ref = e.valueFrom && e.valueFrom.secretKeyRef;
      if (ref && !ref.optional) secretHas(ref.name, ref.key, `${w}: env ${e.name}`);
      const cref = e.valueFrom && e.valueFrom.configMapKeyRef;
      if (cref && !cref.optional && !configMaps.has(cref.name)) errs.push(`${w}: env ${e.name}: ConfigMap '${cref.name}' is not in the base`);
    }
    for (const e of c.envFrom || []) {
      if (e.secretRef && !e.secretRef.optional) secretHas(e.secretRef.name, undefined, `${w}: envFrom`);
      if (e.configMapRef && !e.configMapRef.optional && !configMaps.has(e.configMapRef.name)) errs.push(`${w}: envFrom: ConfigMap '${e.configMapRef.name}' is not in the base`);
    }
    // --config PATH: a file of a mounted ConfigMap holding the server's configuration.
    const argv = [...(c.command || []), ...(c.args || [])];
    const at = argv.indexOf('--config');
    const cfgPath = at >= 0 ? argv[at + 1] : (argv.find((a) => typeof a === 'string' && a.startsWith('--config=')) || '').slice(9) || null;
    if (!cfgPath) {
      errs.push(`${w}: no --config argument`);
      continue;
    }
    const mount = (c.volumeMounts || []).find((m) => path.posix.dirname(cfgPath) === m.mountPath.replace(/\/+$/, ''));
    const vol = mount && volumes.get(mount.name);
    if (!vol || !vol.configMap) {
      errs.push(`${w}: --config ${cfgPath} is not in a mounted ConfigMap`);
      continue;
    }
    const file = path.posix.basename(cfgPath);
    const item = (vol.configMap.items || []).find((it) => it.path === file);
    const key = vol.configMap.items ? item && item.key : file;
    const cm = configMaps.get(vol.configMap.name);
    if (!key || !cm || !cm.data || typeof cm.data[key] !== 'string') {
      errs.push(`${w}: --config ${cfgPath}: no such key in ConfigMap '${vol.configMap.name}'`);
      continue;
    }
    if (mount.subPath) errs.push(`${w}: the config mount uses subPath (ConfigMap updates would not reach it)`);
    let cfg = null;
    try {
      cfg = YAML.parse(cm.data[key]);
    } catch (e) {
      continue; // reported with the ConfigMap
    }
    if (!isPlainObject(cfg)) continue;
    const m = /^(.*):([0-9]+)$/.exec(String(cfg.listen || ''));
    if (!m) errs.push(`${w}: ConfigMap '${cm.metadata.name}' sets no listen host:port`);
    else {
      if (!['0.0.0.0', '[::]', '::', ''].includes(m[1])) errs.push(`${w}: listen ${cfg.listen}: the Service and the probes cannot reach ${m[1]}; listen on 0.0.0.0`);
      if (!ports.some((x) => x.containerPort === Number(m[2]))) errs.push(`${w}: listen port ${m[2]} is not a container port`);
    }
    const shutdown = cfg.shutdown_grace_s === undefined ? 10 : Number(cfg.shutdown_grace_s);
    if (!(grace > shutdown)) errs.push(`terminationGracePeriodSeconds ${grace} must exceed the server's shutdown_grace_s ${shutdown}`);
    const workers = Number(cfg.workers || 0);
    const cpuLimit = quantity(res.limits && res.limits.cpu);
    if (workers === 0) errs.push(`${w}: workers 0 means one per core of the node; set it to the CPU limit`);
    else if (cpuLimit > 0 && workers > Math.ceil(cpuLimit)) errs.push(`${w}: workers ${workers} exceeds the CPU limit ${res.limits.cpu}`);
  }
  return errs;
}

function projectErrors(entry, all, refKeys) {
  const o = entry.obj;
  const errs = [];
  const md = o.metadata || {};
  if (md.namespace !== undefined) errs.push('metadata.namespace is set: the base is namespace-neutral (overlays set it)');
  if (!md.labels || md.labels[NAME_LABEL] !== APP) errs.push(`metadata.labels lacks ${NAME_LABEL}: ${APP}`);
  const deployments = all.filter((x) => x.obj.kind === 'Deployment');
  const podLabels = (name) => {
    const d = deployments.find((x) => x.obj.metadata.name === name);
    return d && d.obj.spec && d.obj.spec.template && d.obj.spec.template.metadata && d.obj.spec.template.metadata.labels;
  };
  switch (o.kind) {
    case 'Deployment':
      errs.push(...deploymentErrors(o, all));
      break;
    case 'ConfigMap':
      for (const [key, value] of Object.entries(o.data || {})) {
        if (key === 'cairn-server.yaml') errs.push(...serverConfigErrors(value, refKeys, `data.${key}`));
      }
      break;
    case 'Service': {
      const sel = (o.spec && o.spec.selector) || {};
      const targets = deployments.filter((d) => labelsMatch(sel, podLabels(d.obj.metadata.name)));
      if (!targets.length) errs.push(`selector ${JSON.stringify(sel)} matches no Deployment's pod labels`);
      for (const p of (o.spec && o.spec.ports) || []) {
        const ok = targets.some((d) =>
          ((d.obj.spec.template.spec && d.obj.spec.template.spec.containers) || []).some((c) =>
            (c.ports || []).some((cp) => (typeof p.targetPort === 'string' ? cp.name === p.targetPort : cp.containerPort === (p.targetPort || p.port))),
          ),
        );
        if (targets.length && !ok) errs.push(`port ${p.name || p.port}: targetPort ${p.targetPort || p.port} is no container port of the selected pods`);
      }
      break;
    }
    case 'PodDisruptionBudget': {
      const sel = selectorLabels(o.spec && o.spec.selector, errs, 'spec.selector');
      const targets = deployments.filter((d) => sel && labelsMatch(sel, podLabels(d.obj.metadata.name)));
      if (sel && !targets.length) errs.push(`selector ${JSON.stringify(sel)} matches no Deployment's pod labels`);
      const hpa = all.find((x) => x.obj.kind === 'HorizontalPodAutoscaler' && targets.some((d) => x.obj.spec.scaleTargetRef.name === d.obj.metadata.name));
      const min = o.spec && o.spec.minAvailable;
      if (hpa && Number.isInteger(min) && min >= hpa.obj.spec.minReplicas) errs.push(`minAvailable ${min} is not below the HPA's minReplicas ${hpa.obj.spec.minReplicas}: node drains would block`);
      break;
    }
    case 'HorizontalPodAutoscaler': {
      const ref = (o.spec && o.spec.scaleTargetRef) || {};
      const d = deployments.find((x) => x.obj.metadata.name === ref.name);
      if (ref.kind !== 'Deployment' || ref.apiVersion !== 'apps/v1' || !d) errs.push(`scaleTargetRef ${ref.apiVersion} ${ref.kind}/${ref.name} is not a Deployment of the base`);
      if (o.spec.minReplicas === undefined || o.spec.minReplicas < 2) errs.push('minReplicas must be at least 2');
      if (d) {
        if (d.obj.spec.replicas !== undefined) errs.push(`Deployment ${ref.name} sets replicas, which every apply would reset under the HPA`);
        const containers = (d.obj.spec.template.spec && d.obj.spec.template.spec.containers) || [];
        for (const m of o.spec.metrics || []) {
          const name = m.resource && m.resource.name;
          if (m.type === 'Resource' && m.resource.target.type === 'Utilization' && !containers.every((c) => c.resources && c.resources.requests && c.resources.requests[name])) {
            errs.push(`${name} utilization needs a ${name} request on every container`);
          }
        }
      }
      if (!o.spec.behavior || !o.spec.behavior.scaleDown || o.spec.behavior.scaleDown.stabilizationWindowSeconds === undefined) errs.push('no behavior.scaleDown.stabilizationWindowSeconds');
      break;
    }
    default:
      break;
  }
  return errs;
}

// Checks across the whole base: the objects Cairn needs are there.
function baseErrors(all) {
  const errs = [];
  const count = (kind) => all.filter((o) => o.obj.kind === kind).length;
  for (const kind of ['Deployment', 'ConfigMap', 'Secret', 'Service', 'PodDisruptionBudget', 'HorizontalPodAutoscaler']) {
    if (!count(kind)) errs.push(`no ${kind} in the base`);
  }
  const deployments = all.filter((o) => o.obj.kind === 'Deployment').map((o) => o.obj.metadata.name);
  for (const d of deployments) {
    if (!all.some((o) => o.obj.kind === 'HorizontalPodAutoscaler' && o.obj.spec && o.obj.spec.scaleTargetRef && o.obj.spec.scaleTargetRef.name === d)) errs.push(`Deployment ${d}: no HorizontalPodAutoscaler targets it`);
    const dep = all.find((o) => o.obj.kind === 'Deployment' && o.obj.metadata.name === d).obj;
    const labels = dep.spec && dep.spec.template && dep.spec.template.metadata && dep.spec.template.metadata.labels;
    if (!all.some((o) => o.obj.kind === 'PodDisruptionBudget' && o.obj.spec && o.obj.spec.selector && labelsMatch(o.obj.spec.selector.matchLabels, labels))) errs.push(`Deployment ${d}: no PodDisruptionBudget selects its pods`);
  }
  if (!all.some((o) => o.obj.kind === 'ConfigMap' && o.obj.data && typeof o.obj.data['cairn-server.yaml'] === 'string')) errs.push('no ConfigMap holds cairn-server.yaml');
  return errs;
}

// ---------------------------------------------------------------- main

function main() {
  const args = parseArgs(process.argv.slice(2));
  let refKeys;
  try {
    const ref = reference(args.serverConfig);
    if (!isPlainObject(ref) || !Object.keys(ref).length) throw new Error('not a mapping of keys');
    refKeys = new Set(Object.keys(ref));
  } catch (e) {
    console.error(`validate: ${args.serverConfig}: ${e.message}`);
    process.exit(2);
  }
  const { objects, problems } = renderBase(args.base);
  let failed = 0;
  let passed = 0;
  for (const p of problems) {
    console.log(`FAIL ${p}`);
    failed++;
  }
  // Later checks index objects by name: they must at least have one.
  const named = objects.filter((o) => o.obj.metadata && typeof o.obj.metadata.name === 'string');
  for (const entry of objects) {
    const o = entry.obj;
    const label = `${o.kind || '?'}/${(o.metadata && o.metadata.name) || '?'} (${entry.file}${entry.doc > 1 ? ` #${entry.doc}` : ''})`;
    const errs = [];
    const Cls = modelClass(o.apiVersion, o.kind);
    if (!Cls) {
      errs.push(`unknown apiVersion/kind ${o.apiVersion} ${o.kind}: kubernetes-models has no such class`);
    } else {
      errs.push(...schemaErrors(Cls, o));
      try {
        errs.push(...unknownKeys(Cls, o));
      } catch (e) {
        errs.push(e.message);
      }
    }
    if (!named.includes(entry)) errs.push('metadata.name missing');
    else if (!errs.some((e) => e.startsWith('schema:') || e.startsWith('unknown '))) {
      // Project rules read fields freely: only on objects of a valid shape.
      try {
        errs.push(...projectErrors(entry, named, refKeys));
      } catch (e) {
        errs.push(`project checks: ${e.message}`);
      }
    }
    if (errs.length) {
      failed++;
      console.log(`FAIL ${label}`);
      for (const e of errs) console.log(`       ${e}`);
    } else {
      passed++;
      console.log(`ok   ${label}`);
    }
  }
  for (const e of baseErrors(named)) {
    console.log(`FAIL base: ${e}`);
    failed++;
  }
  console.log(`validate: ${objects.length} objects rendered from ${args.base}`);
  console.log(`validate: ${passed} passed, ${failed} failed`);
  process.exit(failed === 0 && objects.length > 0 ? 0 : 1);
}

// A crash is not a verdict: exit 2, so that callers can tell it from a rejection.
process.on('uncaughtException', (e) => {
  console.error(`validate: internal error: ${e.stack || e}`);
  process.exit(2);
});
main();
