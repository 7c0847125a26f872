# Python 2.7 driver for tools/oracle.py: runs the ORIGINAL AGM planner (AGGLPlanner) on one case.
#
#   python2.7 oracle_driver_py2.py ORIGINAL_DIR WORKDIR GRAMMAR WORLD MISSION TIMEOUT [PLAN.json]
#
# ORIGINAL_DIR is a checkout of github ljmanso/AGM; none of its code is copied here: this file does
# what its AGGLPlanner/agglplan.py (and the `agglplanner` command it calls) do, with every generated
# file in WORKDIR instead of /tmp (so runs can go in parallel) and the results read from the planner
# object instead of its printout.  The planner's own printout goes to WORKDIR/original.log; one JSON
# object goes to stdout.  Include files are looked up as the original does ('/', '.', then the
# AGGLPATH directories, ';'-separated); tools/oracle.py sets AGGLPATH.
#
# With PLAN.json (a JSON list of {"rule", "params"}) it plans nothing: it applies those steps with the
# original's generated rule code (each step's left-hand side checked) and says if the mission holds.
import imp, inspect, json, os, sys, threading, time, traceback

orig, workdir, grammar, world, mission, timeout = sys.argv[1:7]
timeout = float(timeout)
replay = json.load(open(sys.argv[7])) if len(sys.argv) > 7 else None
sys.path[:0] = [os.path.join(orig, 'python'), os.path.join(orig, 'AGGLPlanner')]
grammar, world, mission = [os.path.abspath(p) for p in (grammar, world, mission)]
os.chdir(workdir)
out = os.fdopen(os.dup(1), 'w')            # our JSON; the original prints on fd 1 -> the log
log = os.open('original.log', os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
os.dup2(log, 1)
os.dup2(log, 2)
sys.stdout = sys.stderr = os.fdopen(1, 'w', 0)
result = {'outcome': 'error', 'plan': None, 'cost': None, 'rules_cost': None, 'explored': None,
          'end': None, 'plans_found': None, 'search_seconds': None, 'message': ''}
stage = ['import']


def load():
    """Parse the grammar and mission and generate their code, as agglplan.py does."""
    from parseAGGL import AGMFileDataParsing
    import generateAGGLPlannerCode as gen
    import xmlModelParser
    stage[0] = 'parse grammar'
    agm = AGMFileDataParsing.fromFile(grammar)
    stage[0] = 'generate domain code'
    agm.generateAGGLPlannerCode(os.path.join(workdir, 'domain.py'), skipPassiveRules=True)
    stage[0] = 'generate target code'
    if mission.lower().endswith('.aggt'):
        fn, arg = gen.generateTarget_AGGT, AGMFileDataParsing.targetFromFile(mission)
    else:
        if not hasattr(gen, 'generateTarget'):
            raise RuntimeError('this original has no generateTarget: it plans only .aggt missions, not XML targets')
        fn, arg = gen.generateTarget, xmlModelParser.graphFromXMLFile(mission)
    # Newer originals take the grammar first (generateTarget_AGGT(agm, target)), older ones do not.
    code = fn(agm, arg) if inspect.getargspec(fn).args[0] == 'agm' else fn(arg)
    with open(os.path.join(workdir, 'target.py'), 'w') as f:
        f.write(code)
    stage[0] = 'load generated code'
    rules = imp.load_source('module__na_me', os.path.join(workdir, 'domain.py')).RuleSet()
    target = imp.load_source('modeeeule__na_me', os.path.join(workdir, 'target.py')).CheckTarget
    return agm, rules, target


def do_replay(agm, rules, target):
    import xmlModelParser
    from agglplannerplan import WorldStateHistory
    stage[0] = 'replay'
    node = WorldStateHistory([xmlModelParser.graphFromXMLFile(world), agm.getInitiallyAwakeRules()])
    triggers = rules.getTriggers()
    rep = {'steps': len(replay), 'applied': 0, 'achieved': False, 'cost': None, 'error': ''}
    result.update(outcome='replayed', replay=rep)
    for step in replay:
        try:
            params = dict((str(k), str(v)) for k, v in step['params'].items())
            node = triggers[str(step['rule'])](node, params, checked=False)
        except Exception as e:
            rep['error'] = 'step %d (%s): %s: %s' % (rep['applied'] + 1, step['rule'], type(e).__name__, e)
            return
        rep['applied'] += 1
    rep.update(achieved=bool(target(node.graph)[1]), cost=float(node.cost))


def do_plan(agm, rules, target):
    import agglplanner
    stage[0] = 'plan'
    resultfile = open(os.path.join(workdir, 'result.plan'), 'w')
    p = agglplanner.AGGLPlanner(agm, rules, world, target, '', dict(), [], resultfile)
    timer = threading.Timer(max(timeout - (time.time() - t0), 0.01), p.setStopFlag)
    timer.daemon = True
    timer.start()
    plan = p.run()
    timer.cancel()
    resultfile.close()
    end = p.end_condition.get()
    result.update(end=end, explored=p.explored.get(), plans_found=len(p.results),
                  search_seconds=getattr(p, 'timeElapsed', None))
    if end == 'ExternalFlag':
        result['outcome'] = 'timeout'
    elif plan is not None and len(p.results) > 0:
        costs = dict((r.name, float(r.cost)) for r in agm.agm.rules)
        steps = []
        for a in plan.data:
            # '#!NAME' marks a hierarchical action already decomposed into the steps before it.
            decomposed = a.name.startswith('#!')
            hierarchical = a.hierarchical or (decomposed and a.name[2:].startswith('*'))
            steps.append({'rule': a.name.lstrip('#!*'), 'hierarchical': hierarchical, 'decomposed': decomposed,
                          'params': dict((str(k), str(v)) for k, v in a.parameters.items())})
        best = min(p.results, key=lambda r: r.cost)
        result.update(outcome='solved', plan=steps, cost=float(best.cost),
                      rules_cost=sum(costs.get(s['rule'], 0.0) for s in steps if not s['decomposed']))
    elif end == 'TimeLimit':
        result['outcome'] = 'timeout'
    else:
        result['outcome'] = 'unsolvable'


t0 = time.time()
try:
    loaded = load()
    (do_plan if replay is None else do_replay)(*loaded)
except BaseException as e:  # the original's failures are facts to report, whatever they are
    result['message'] = '%s: %s: %s' % (stage[0], type(e).__name__, str(e).strip()[:500])
    traceback.print_exc()
result['seconds'] = time.time() - t0
out.write(json.dumps(result) + '\n')
out.flush()
os._exit(0)   # the original may leave threads behind
