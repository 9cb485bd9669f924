<?xml version="1.0" encoding="UTF-8"?>
<!-- Grasp a garment by its structural region and hang it on the peg (Chen et al., Sec. III-C).
     Every {key} not written by a node comes from config/executive.yaml. Opens in Groot2. -->
<root BTCPP_format="4" main_tree_to_execute="HangGarment">
  <BehaviorTree ID="HangGarment">
    <Sequence>
      <MoveToJoints name="StartAtHome" joints="{home}" speed="{joint_speed}"/>
      <OpenGripper name="OpenToStart"/>
      <SetBlackboard name="NothingGraspedYet" value="no garment grasped and lifted within the attempts" output_key="not_grasped"/>
      <!-- A whole task: grasp, carry, hang, check. A garment that falls off the peg or out of
           the fingers is looked for again on the table (where it usually lands); one that was
           never grasped ends the task. -->
      <RetryUntilSuccessful name="TaskAttempts" num_attempts="{task_attempts}">
        <Sequence name="Task">
          <Fallback name="GraspOrGiveUp">
            <RetryUntilSuccessful name="Attempts" num_attempts="{attempts}">
              <Fallback name="AttemptOrRecover">
                <SubTree ID="GraspAndLift" _autoremap="true"/>
                <!-- A failed attempt leaves the gripper open and the arm at home, then fails so
                     that the retry starts over with a fresh look. -->
                <ForceFailure name="FailAfterRecovering">
                  <SubTree ID="Recover" _autoremap="true"/>
                </ForceFailure>
              </Fallback>
            </RetryUntilSuccessful>
            <GiveUp reason="{not_grasped}" end_task="true"/>
          </Fallback>
          <Fallback name="HangOrLookAgain">
            <Sequence name="HangAndCheck">
              <SubTree ID="Hang" _autoremap="true"/>
              <SubTree ID="CheckHanging" _autoremap="true"/>
            </Sequence>
            <!-- A failure on the way (the fingers read empty over the rod, a refused move) may
                 still have left the garment on the peg: look there before the table. -->
            <Sequence name="OnThePegAfterAll">
              <SubTree ID="Recover" _autoremap="true"/>
              <SubTree ID="CheckHanging" _autoremap="true"/>
            </Sequence>
            <ForceFailure name="LookAgain">
              <SetBlackboard name="AfterAFall" value="not found after falling" output_key="not_grasped"/>
            </ForceFailure>
          </Fallback>
        </Sequence>
      </RetryUntilSuccessful>
    </Sequence>
  </BehaviorTree>

  <BehaviorTree ID="GraspAndLift">
    <Sequence>
      <Timeout name="PerceptionTimeout" msec="{perception_timeout_ms}">
        <WaitForGrasp name="Perceive" grasp="{grasp}"/>
      </Timeout>
      <SymmetricGrasp name="ChooseFingerOrder" pose="{grasp}" out="{grasp}"/>
      <ApproachPose name="PreGraspPose" pose="{grasp}" distance="{pre_grasp_offset}" approach="{pre_grasp}"/>
      <MoveJoint name="PreGrasp" target="{pre_grasp}" speed="{joint_speed}"/>
      <InsertionPose name="InsertionEnd" pose="{grasp}" out="{inserted}"/>
      <MoveLinear name="Insert" target="{inserted}" speed="{insert_speed}"/>
      <CloseGripper name="Grasp"/>
      <Translate name="LiftPose" pose="{grasp}" z="{lift_height}" point_down="true" out="{lifted}"/>
      <MoveLinear name="Lift" target="{lifted}" speed="{carry_speed}"/>
      <Sequence name="LiftCheck">
        <IsHolding name="GripperHolds"/>
        <RegionLeft name="RegionLeftTable" grasp="{grasp}"/>
      </Sequence>
    </Sequence>
  </BehaviorTree>

  <BehaviorTree ID="Recover">
    <Sequence>
      <OpenGripper name="OpenToRetry"/>
      <CurrentPose name="Here" pose="{here}"/>
      <Translate name="AboveHere" pose="{here}" z="0.1" out="{above}"/>
      <!-- Clears the garment when the arm is low; near the top of its reach (after a lift) the
           back-off may be unreachable and is skipped. The move home is checked on its own. -->
      <ForceSuccess name="BackOffIfReachable">
        <MoveLinear name="BackOff" target="{above}" speed="{carry_speed}"/>
      </ForceSuccess>
      <MoveToJoints name="RetreatHome" joints="{home}" speed="{joint_speed}"/>
    </Sequence>
  </BehaviorTree>

  <BehaviorTree ID="Hang">
    <Sequence>
      <Translate name="OverHookPose" pose="{hook}" z="{hook_clearance}" out="{over_hook}"/>
      <!-- Carried only while held: fingers that shut (the garment slipped out) stop the carry at once. -->
      <ReactiveSequence name="CarryWhileHolding">
        <IsHolding name="StillHolding" min_width="{carry_min_width}"/>
        <Sequence name="Carry">
          <!-- The carry line runs near the top of the arm's reach: arrive in the configuration
               from which the line over the rod can be driven. -->
          <MoveJointBeforeLine name="ToWaypoint" target="{waypoint}" line_to="{over_hook}" speed="{joint_speed}"/>
          <!-- The garment swings after the carry: let it hang still in front of the peg, so
               that the rod catches it squarely when it is carried across. -->
          <Sleep name="LetItSettle" msec="1000"/>
          <MoveLinear name="OverHook" target="{over_hook}" speed="{carry_speed}"/>
          <MoveLinear name="OntoHook" target="{hook}" speed="{carry_speed}"/>
        </Sequence>
      </ReactiveSequence>
      <OpenGripper name="Release"/>
      <!-- Let the collar drop off the open fingers before they go back up past it. -->
      <Sleep name="LetGo" msec="1000"/>
      <MoveLinear name="Retreat" target="{over_hook}" speed="{carry_speed}"/>
      <!-- Home the way the garment came: back over the rod to the waypoint, so that the arm's
           path home does not brush the garment now draped along the rod. -->
      <MoveLinear name="BackOverRod" target="{waypoint}" speed="{carry_speed}"/>
      <MoveToJoints name="ReturnHome" joints="{home}" speed="{joint_speed}"/>
    </Sequence>
  </BehaviorTree>

  <!-- Closed loop: the task has succeeded only if the camera sees the garment on the peg, once
       it has had time to slide off and the arm is out of the view. -->
  <BehaviorTree ID="CheckHanging">
    <Sequence>
      <Sleep name="LetItHang" msec="{hang_settle_ms}"/>
      <IsHanging name="HangCheck"/>
    </Sequence>
  </BehaviorTree>

  <!-- The node palette for Groot2: `garmentflow tree model` writes it; a test keeps it current. -->
  <TreeNodesModel>
    <Action ID="ApproachPose">
      <input_port name="pose" type="Pose">the pose to approach</input_port>
      <input_port name="distance" type="double">metres back along the pose's Z</input_port>
      <output_port name="approach" type="Pose">the pose moved back</output_port>
    </Action>
    <Action ID="CloseGripper">
      <input_port name="force" type="double" default="{grip_force}">force limit, newtons</input_port>
      <input_port name="timeout_ms" type="unsigned int" default="{motion_timeout_ms}">longest the move may take</input_port>
    </Action>
    <Action ID="CurrentPose">
      <output_port name="pose" type="Pose">the tool pose from the measured joints</output_port>
    </Action>
    <Action ID="GiveUp">
      <input_port name="reason" type="std::string">said in the status</input_port>
      <input_port name="end_task" type="bool" default="false">also end the whole task, whatever retries enclose this</input_port>
    </Action>
    <Action ID="InsertionPose">
      <input_port name="pose" type="Pose">the perceived grasp pose</input_port>
      <input_port name="depth" type="double" default="{insert_depth}">metres on along the pose's Z</input_port>
      <output_port name="out" type="Pose">where the insertion ends: never under the table top</output_port>
    </Action>
    <Condition ID="IsHanging">
      <input_port name="held_ms" type="unsigned int" default="{hang_held_ms}">the check must have said hanging this long without a break</input_port>
      <input_port name="max_age_ms" type="unsigned int" default="{hang_max_age_ms}">an older reading is none</input_port>
    </Condition>
    <Condition ID="IsHolding">
      <input_port name="min_width" type="double" default="{held_min_width}">narrower than this holds nothing, m</input_port>
    </Condition>
    <Action ID="MoveJoint">
      <input_port name="target" type="Pose">tool pose to reach</input_port>
      <input_port name="speed" type="double">joint speed, rad/s</input_port>
      <input_port name="timeout_ms" type="unsigned int" default="{motion_timeout_ms}">longest the move may take</input_port>
    </Action>
    <Action ID="MoveJointBeforeLine">
      <input_port name="target" type="Pose">tool pose to reach</input_port>
      <input_port name="line_to" type="Pose">the pose a straight line goes to next: reach the target in a configuration it can start from</input_port>
      <input_port name="speed" type="double">joint speed, rad/s</input_port>
      <input_port name="timeout_ms" type="unsigned int" default="{motion_timeout_ms}">longest the move may take</input_port>
    </Action>
    <Action ID="MoveLinear">
      <input_port name="target" type="Pose">tool pose to reach</input_port>
      <input_port name="speed" type="double">tool speed, m/s</input_port>
      <input_port name="timeout_ms" type="unsigned int" default="{motion_timeout_ms}">longest the move may take</input_port>
    </Action>
    <Action ID="MoveToJoints">
      <input_port name="joints" type="std::vector&lt;double&gt;">six joint angles, radians</input_port>
      <input_port name="speed" type="double">joint speed, rad/s</input_port>
      <input_port name="timeout_ms" type="unsigned int" default="{motion_timeout_ms}">longest the move may take</input_port>
    </Action>
    <Action ID="OpenGripper">
      <input_port name="width" type="double" default="{open_width}">opening, metres</input_port>
      <input_port name="force" type="double" default="{grip_force}">force limit, newtons</input_port>
      <input_port name="timeout_ms" type="unsigned int" default="{motion_timeout_ms}">longest the move may take</input_port>
    </Action>
    <Action ID="RegionLeft">
      <input_port name="grasp" type="Pose">where the region was grasped</input_port>
      <input_port name="radius" type="double" default="{slip_radius}">a region this close to it has slipped back, m</input_port>
    </Action>
    <Action ID="SymmetricGrasp">
      <input_port name="pose" type="Pose">a grasp pose</input_port>
      <output_port name="out" type="Pose">the pose or its half-turn about Z, whichever the arm reaches nearer</output_port>
    </Action>
    <Action ID="Translate">
      <input_port name="pose" type="Pose">the pose to move</input_port>
      <input_port name="x" type="double" default="0">metres along the base X</input_port>
      <input_port name="y" type="double" default="0">metres along the base Y</input_port>
      <input_port name="z" type="double" default="0">metres along the base Z</input_port>
      <input_port name="point_down" type="bool" default="false">also turn the tool to point straight down, keeping its heading</input_port>
      <output_port name="out" type="Pose">the moved pose</output_port>
    </Action>
    <Action ID="WaitForGrasp">
      <output_port name="grasp" type="Pose">the grasp pose of the first fresh frame</output_port>
      <input_port name="max_misses" type="int" default="{max_misses}">frames without a region before failing</input_port>
    </Action>
  </TreeNodesModel>
</root>
