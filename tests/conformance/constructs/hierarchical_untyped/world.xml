<AGMModel>
	<symbol id="1" type="ta" x="100" y="0" />
	<symbol id="2" type="tb" x="200" y="0" />
</AGMModel>
