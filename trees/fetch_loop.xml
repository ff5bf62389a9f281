<?xml version="1.0"?>
<!--
  The perceive -> plan -> grasp loop shared by the task trees.

  Blackboard inputs (given by `executive run` or by the including tree):
    targets         what to fetch: object ids as perception numbers them, category names, or "all"
    seed            scene seed for the robot's reset
    max_grasps      guard: the loop fails once this many grasps have been tried
    grasp_attempts  tries per planned grasp before replanning from a fresh observation
  Blackboard outputs: done (true when the planner reported that nothing is left), grasps,
    abandoned (the objects the robot gave up on), and the last observation, scene, target_ids,
    plan and grasp_result.
  A perception or planner node that goes away (killed, frozen, cut off) fails its call; the
  call is made once more when the node is back (RetryAfterReconnect waits up to the run's
  node wait), and a planner that came back is first told again that the task began.
-->
<root BTCPP_format="4">

  <BehaviorTree ID="FetchLoop">
    <Sequence>
      <Script code="grasps := 0; done := false"/>
      <ResetRobot seed="{seed}"/>
      <BeginTask epoch="{planner_epoch}"/>
      <!-- KeepRunningUntilFailure ends the loop with FAILURE both when the planner reported
           done and when a step failed; the Fallback tells the two apart by `done`. -->
      <Fallback>
        <KeepRunningUntilFailure>
          <Sequence>
            <ScriptCondition code="!done"/>
            <SubTree ID="PerceivePlanGrasp" _autoremap="true"/>
          </Sequence>
        </KeepRunningUntilFailure>
        <ScriptCondition code="done"/>
      </Fallback>
    </Sequence>
  </BehaviorTree>

  <!-- One step: fresh observation, perception, plan, and the plan's first grasp. -->
  <BehaviorTree ID="PerceivePlanGrasp">
    <Sequence>
      <GraspBudgetLeft used="{grasps}" limit="{max_grasps}"/>
      <!-- A target out of sight for a frame (occluded, missed by the detector) is looked
           for again in a fresh frame before the step gives up. -->
      <RetryUntilSuccessful num_attempts="3">
        <Sequence>
          <Observe observation="{observation}"/>
          <RetryAfterReconnect kind="perception">
            <Perceive observation="{observation}" scene="{scene}"/>
          </RetryAfterReconnect>
          <UpdateTargets scene="{scene}" targets="{targets}" memory="{target_memory}" removed="{removed}"
                         target_ids="{target_ids}"/>
        </Sequence>
      </RetryUntilSuccessful>
      <RetryAfterReconnect kind="planner">
        <Sequence>
          <!-- a planner restarted since the task began has forgotten the task's looks -->
          <Fallback>
            <NodeUnchanged kind="planner" epoch="{planner_epoch}"/>
            <BeginTask epoch="{planner_epoch}"/>
          </Fallback>
          <Plan scene="{scene}" targets="{target_ids}" abandoned="{abandoned}" plan="{plan}"/>
        </Sequence>
      </RetryAfterReconnect>
      <Fallback>
        <Sequence>
          <PlanIsDone plan="{plan}"/>
          <Script code="done := true"/>
        </Sequence>
        <!-- A grasp that still fails after its retries is not fatal: the next step replans
             from a fresh observation, and the guard above bounds the total.  When the robot
             gives up on the object (out of reach, too many failed tries), the next plans leave
             it be (Plan fails, with the robot's reason, once only such objects stand between
             the task and its end) until a grasp of what lies on or under it changed its place. -->
        <Sequence>
          <ForceSuccess>
            <RetryUntilSuccessful num_attempts="{grasp_attempts}">
              <Fallback>
                <Sequence>
                  <GraspBudgetLeft used="{grasps}" limit="{max_grasps}"/>
                  <Script code="grasps += 1"/>
                  <ExecuteGrasp plan="{plan}" scene="{scene}" result="{grasp_result}" removed="{removed}"/>
                </Sequence>
                <!-- no second try of an object the robot just gave up on, nor of a grasp that
                     moved something: the scene changed, and the next step looks afresh -->
                <Inverter>
                  <Sequence>
                    <GraspNotAbandoned result="{grasp_result}"/>
                    <GraspMovedNothing result="{grasp_result}"/>
                  </Sequence>
                </Inverter>
              </Fallback>
            </RetryUntilSuccessful>
          </ForceSuccess>
          <RememberAbandoned result="{grasp_result}" plan="{plan}" scene="{scene}" abandoned="{abandoned}"/>
        </Sequence>
      </Fallback>
    </Sequence>
  </BehaviorTree>

</root>
